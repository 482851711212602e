// fogrig monitor page: the router, the runs list; the live view (live.js) and a run's report
// (report.js, from the JSON API or from data inlined by `fogrig report`). Plain DOM + uPlot.
import { el, fmt, badge, getJSON } from './common.js';
import { renderLive } from './live.js';
import { renderReport } from './report.js';

const inlined = document.getElementById('fogrig-data');
const DATA = inlined ? JSON.parse(inlined.textContent) : null;

// ---- routing ------------------------------------------------------------------------------
let teardown = null;
function route() {
  if (teardown) { teardown(); teardown = null; }
  const app = document.getElementById('app');
  app.replaceChildren();
  if (DATA) {
    document.getElementById('nav').style.display = 'none';
    document.getElementById('conn').textContent = `report generated ${DATA.generated_at}`;
    renderReport(app, DATA, false);
    return;
  }
  const h = location.hash || '#/live';
  document.getElementById('nav-live').classList.toggle('active', h.startsWith('#/live'));
  document.getElementById('nav-runs').classList.toggle('active', h.startsWith('#/runs'));
  const m = h.match(/^#\/runs\/(\d+)$/);
  if (m) loadReport(app, Number(m[1]));
  else if (h.startsWith('#/runs')) renderRuns(app);
  else teardown = renderLive(app);
}
window.addEventListener('hashchange', route);
window.addEventListener('DOMContentLoaded', route);

// ---- runs list ----------------------------------------------------------------------------
async function renderRuns(app) {
  const j = await getJSON('/api/runs');
  if (j.error) { app.append(el('div', { class: 'card error', text: j.error })); return; }
  const rows = j.runs.slice().reverse().map((r) => el('tr', { 'data-run': r.run_id },
    el('td', {}, el('a', { href: `#/runs/${r.run_id}`, text: r.run_id })), el('td', { text: r.plan_name }), el('td', { text: r.campaign || '-' }),
    el('td', {}, badge(r.status)), el('td', { text: r.started_at }), el('td', { text: r.ended_at || '-' }),
    el('td', { class: 'num', text: r.sample_count }), el('td', { class: 'num', text: fmt(r.gyro_rate_hz) }),
    el('td', {}, el('a', { href: `#/runs/${r.run_id}`, text: 'report' }), ' · ', el('a', { href: `/api/runs/${r.run_id}/samples.csv`, text: 'CSV' }), ' · ', el('a', { href: `/api/runs/${r.run_id}`, text: 'JSON' }))));
  app.append(el('div', { class: 'card' }, el('h2', { text: `Runs (${j.runs.length})` }),
    el('table', { id: 'runs' }, el('thead', {}, el('tr', {}, ['run', 'plan', 'campaign', 'status', 'started (UTC)', 'ended (UTC)', 'samples', 'gyro Hz', ''].map((t) => el('th', { text: t })))), el('tbody', {}, rows))));
}

// ---- report -------------------------------------------------------------------------------
async function loadReport(app, id) {
  app.append(el('div', { class: 'muted', text: `loading run ${id}…` }));
  const [run, samples, allan, segments, calibration] = await Promise.all([
    getJSON(`/api/runs/${id}`), getJSON(`/api/runs/${id}/samples?max_points=2000`),
    getJSON(`/api/runs/${id}/allan`), getJSON(`/api/runs/${id}/segments`), getJSON(`/api/runs/${id}/calibration`)]);
  app.replaceChildren();
  if (run.error) { app.append(el('div', { class: 'card error', text: run.error })); return; }
  renderReport(app, { run_id: id, run, samples, allan, segments, calibration }, true);
}
