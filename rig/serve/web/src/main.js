// fogrig monitor page: the live view (WebSocket /api/live), the runs list and a run's report
// (from the JSON API, or from data inlined by `fogrig report`). Plain DOM + uPlot.
import uPlot from 'uplot';

const COLORS = ['#d92d20', '#079455', '#7a5af8', '#f79009', '#0ba5ec', '#dd2590', '#475467'];
const RAW_COLOR = '#98a2b3';
const CMD_COLOR = '#101828';
const TEMP_COLOR = '#b54708';
const PAUSE_FILL = 'rgba(247,144,9,0.18)';
const GAP_COLOR = '#d92d20';

// Where a filter's result would read as a bug, a note shown where the user meets the filter
// (the live legend's tooltip, the report's segment table). rwe-akfg: the seed paper's own Table 2
// (RWE-AKFG RMSE_steady up to 4.67 deg/s after steps) and docs/replication.md, "Table 2".
const FILTER_NOTES = {
  'rwe-akfg': {
    short: 'does not follow steps',
    text: 'rwe-akfg does not follow rate steps: after a step it lags for seconds to minutes, so its RMSE after a step is far above the other filters and its T_conv often "> seg". '
      + 'This is the method, not a fault: the seed paper\'s own Table 2 shows it (RWE-AKFG RMSE_steady up to 4.67 deg/s after steps), and docs/replication.md (Table 2) reproduces it. '
      + 'Use it on static data; dfakf or cskf follow steps.',
  },
};
/// A label's filter type: from the run's record when known, else the label itself.
const filterType = (label, info) => (info && info.type) || label;
function filterTooltip(label, info) {
  const type = filterType(label, info);
  const note = FILTER_NOTES[type];
  return [`${label}${type !== label ? ` (${type})` : ''}`, info && info.description, note && `Note: ${note.text}`].filter(Boolean).join('\n\n');
}
/// Sets the title (tooltip) of uPlot's legend rows: titleOf(label) -> text or null.
function legendTitles(u, titleOf) {
  for (const row of u.root.querySelectorAll('.u-legend tr.u-series')) {
    const lab = row.querySelector('.u-label');
    const t = lab ? titleOf(lab.textContent) : null;
    if (t) { row.title = t; row.setAttribute('data-tooltip', 'filter'); }
  }
}
const minus = (a, b) => a.map((v, i) => (v === null || v === undefined || b[i] === null || b[i] === undefined ? null : v - b[i]));
/// The residual axis fitted to the noise: median +- 8 robust sigma (1.4826 MAD) of the values
/// in view, so that ramps and filter transients (a minority of the points) do not set the scale.
function robustRange(arrays) {
  const v = [];
  for (const a of arrays) for (const x of a) if (x !== null && Number.isFinite(x)) v.push(x);
  if (v.length < 3) return null;
  const stride = Math.max(1, Math.floor(v.length / 5000));
  const s = Float64Array.from(v.filter((_, i) => i % stride === 0)).sort();
  const med = s[s.length >> 1];
  const dev = s.map((x) => Math.abs(x - med)).sort();
  const half = Math.max(8 * 1.4826 * dev[dev.length >> 1], 1e-4);
  return [med - half, med + half];
}
const inlined = document.getElementById('fogrig-data');
const DATA = inlined ? JSON.parse(inlined.textContent) : null;

// What the browser test reads (and a curious operator in the console).
window.fogrig = { livePoints: 0, liveUpdates: 0, tableUpdates: 0, allanPoints: 0, reportRendered: false };

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children.flat()) if (c !== null && c !== undefined) e.append(c instanceof Node ? c : String(c));
  return e;
}
const fmt = (v, d = 4) => (v === null || v === undefined || Number.isNaN(v) ? '-' : typeof v === 'number' ? +v.toPrecision(d) + '' : String(v));
const fixed = (v, d = 3) => (v === null || v === undefined || !Number.isFinite(v) ? '-' : v.toFixed(d));
const dur = (s) => {
  if (s === null || s === undefined || !Number.isFinite(s)) return '-';
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return h ? `${h}h${String(m).padStart(2, '0')}m${String(r).padStart(2, '0')}s` : m ? `${m}m${String(r).padStart(2, '0')}s` : `${r}s`;
};
const statusClass = (s) => (s === 'completed' ? 'ok' : s === 'running' ? 'warning' : s === 'idle' ? 'muted' : 'error');
const badge = (s) => el('span', { class: `badge ${statusClass(s)}`, text: s });

async function getJSON(url) {
  const r = await fetch(url);
  const j = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
  if (!r.ok) return { error: j.error || `HTTP ${r.status}` };
  return j;
}

function chartWidth(container) {
  return Math.max(300, (container.clientWidth || 900) - 4);
}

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

// ---- live view ----------------------------------------------------------------------------
function renderLive(app) {
  const conn = document.getElementById('conn');
  const head = el('div', { class: 'card', id: 'live-head' });
  const toggles = el('div', { class: 'toggles', id: 'live-toggles' });
  const viewBox = el('div', { class: 'toggles', id: 'live-view' });
  const chartBox = el('div', { id: 'live-chart' });
  const chartTitle = el('h3', { id: 'live-title', text: 'Rate [deg/s]' });
  const tableBody = el('tbody', { id: 'table-state' });
  const counters = el('dl', { class: 'kv', id: 'counters' });
  const events = el('div', { class: 'events', id: 'events' });
  // The Table card sits under the chart, in the wide column: in the narrow one its seven columns
  // were cut off (status, fault) at 1400 px.
  app.append(
    head,
    el('div', { class: 'grid' },
      el('div', {},
        el('div', { class: 'card' }, chartTitle, viewBox, toggles, chartBox,
          el('div', { class: 'muted legend-note' }, el('span', { class: 'swatch pause' }), ' paused  ', el('span', { class: 'swatch gap' }), ' gap (frames missing)')),
        el('div', { class: 'card', id: 'table-card' }, el('h3', { text: 'Table' }),
          el('table', { id: 'table-axes' }, el('thead', {}, el('tr', {}, ['axis', 'mode', 'rate °/s', 'pos °', 'AT_RATE', 'status', 'fault'].map((t) => el('th', { text: t })))), tableBody))),
      el('div', {},
        el('div', { class: 'card' }, el('h3', { text: 'Link and pipeline' }), counters),
        el('div', { class: 'card' }, el('h3', { text: 'Events' }), events))));

  let st = null; // per-run state
  let plot = null;
  let dirty = false;
  let closed = false;
  let ws = null;
  let retry = null;
  // What the chart shows; kept across runs while the page is open.
  const view = { mode: 'rate', temp: true, fit: true };

  const radio = (mode, text) => el('label', {}, el('input', { type: 'radio', name: 'live-mode', value: mode, 'data-view': mode, ...(view.mode === mode ? { checked: '' } : {}), onchange: () => { view.mode = mode; buildPlot(); } }), ' ', text);
  viewBox.append(el('span', { class: 'muted', text: 'show: ' }), radio('rate', 'rate'), radio('residual', 'residual (rate − commanded)'), radio('both', 'both'),
    el('label', {}, el('input', { type: 'checkbox', checked: '', 'data-view': 'temperature', onchange: (e) => { view.temp = e.target.checked; buildPlot(); } }), ' gyro temperature'),
    el('label', { title: 'residual axis: median ± 8 robust sigma of the residuals in view, so that the noise and a filter\'s quality show; transients after a step go off-scale. Unchecked: the full range.' },
      el('input', { type: 'checkbox', checked: '', 'data-view': 'fit', onchange: (e) => { view.fit = e.target.checked; buildPlot(); } }), ' fit residual axis to the noise'));

  function resetState(msg) {
    const labels = msg.run ? msg.run.filters.slice() : Object.keys(msg.filtered || {});
    // Time base: device time (the experiment's clock); the monitor keeps history_s of wall time,
    // which is history_s x speed of device time.
    const speed = msg.run && msg.run.speed > 0 ? msg.run.speed : 1;
    st = { run: msg.run, status: msg.status, labels, x: [], min: [], max: [], cmd: [], temp: [], f: labels.map(() => []), on: labels.map(() => true), pos: new Map(), pushed: 0, dropped: 0, pending: new Map(), history: (msg.history_s || 60) * speed, historyText: `last ${fmt((msg.history_s || 60) * speed, 3)} s of device time${speed !== 1 ? ` (${fmt(msg.history_s || 60, 3)} s of wall time at x${fmt(speed)})` : ''}`, gaps: [], pauses: [], info: {}, resRange: null };
    toggles.replaceChildren();
    labels.forEach((l, i) => {
      const cb = el('input', { type: 'checkbox', checked: '', 'data-filter': l, onchange: (e) => { st.on[i] = e.target.checked; for (const k of st.fidx[i] || []) plot && plot.setSeries(k, { show: e.target.checked }); dirty = true; } });
      toggles.append(el('label', { 'data-filter-label': l }, cb, ' ', l, el('span', { class: 'note-mark' })));
    });
    buildPlot();
    events.replaceChildren();
    describeFilters();
    // The filters' types and descriptions (a label need not be a type name) come from the run's
    // record in the database; a run the database does not hold keeps the label-only tooltips.
    if (msg.run && msg.run.run_id) {
      const s0 = st;
      getJSON(`/api/runs/${msg.run.run_id}`).then((j) => {
        if (st !== s0 || j.error || !Array.isArray(j.filters)) return;
        for (const f of j.filters) st.info[f.filter] = f;
        describeFilters();
      });
    }
  }

  // The legend's tooltips (the toggles and uPlot's legend): what the filter is, and a note where
  // its behaviour would read as a bug (FILTER_NOTES).
  function describeFilters() {
    st.labels.forEach((l) => {
      const text = filterTooltip(l, st.info[l]);
      const note = FILTER_NOTES[filterType(l, st.info[l])];
      const lab = toggles.querySelector(`label[data-filter-label="${CSS.escape(l)}"]`);
      if (lab) {
        lab.title = text;
        lab.querySelector('.note-mark').textContent = note ? ` ⚠ ${note.short}` : '';
      }
    });
    if (plot) legendTitles(plot, (label) => {
      const l = st.labels.find((x) => label === x || label === `${x} − cmd`);
      return l === undefined ? null : filterTooltip(l, st.info[l]);
    });
    window.fogrig.liveTooltips = Object.fromEntries(st.labels.map((l) => [l, filterTooltip(l, st.info[l])]));
  }

  // Residual view: rate minus the commanded rate, per series, on its own axis. The commanded rate
  // is the step's target, so a ramp shows as a transient; "fit" scales the axis to the noise.
  function buildPlot() {
    if (plot) { plot.destroy(); plot = null; }
    const L = st.labels;
    const showRate = view.mode !== 'residual', showRes = view.mode !== 'rate';
    const series = [{}], cols = [() => st.x], bands = [], resCols = [];
    st.fidx = L.map(() => []);
    if (showRate) {
      const a = series.length;
      series.push({ label: 'raw min', stroke: RAW_COLOR, width: 1, scale: 'y' }, { label: 'raw max', stroke: RAW_COLOR, width: 1, scale: 'y' });
      cols.push(() => st.min, () => st.max);
      bands.push({ series: [a + 1, a], fill: 'rgba(152,162,179,0.35)' });
      L.forEach((l, i) => { st.fidx[i].push(series.length); series.push({ label: l, stroke: COLORS[i % COLORS.length], width: 1.5, scale: 'y', show: st.on[i] }); cols.push(() => st.f[i]); });
      series.push({ label: 'commanded', stroke: CMD_COLOR, width: 1, dash: [6, 4], scale: 'y' });
      cols.push(() => st.cmd);
    }
    if (showRes) {
      const a = series.length;
      series.push({ label: 'raw min − cmd', stroke: RAW_COLOR, width: 1, scale: 'res' }, { label: 'raw max − cmd', stroke: RAW_COLOR, width: 1, scale: 'res' });
      resCols.push(cols.length, cols.length + 1);
      cols.push(() => minus(st.min, st.cmd), () => minus(st.max, st.cmd));
      bands.push({ series: [a + 1, a], fill: 'rgba(152,162,179,0.35)' });
      L.forEach((l, i) => {
        st.fidx[i].push(series.length);
        series.push({ label: `${l} − cmd`, stroke: COLORS[i % COLORS.length], width: 1.5, scale: 'res', show: st.on[i], ...(showRate ? { dash: [3, 2] } : {}) });
        resCols.push(cols.length);
        cols.push(() => minus(st.f[i], st.cmd));
      });
    }
    if (view.temp) {
      series.push({ label: 'gyro °C', stroke: TEMP_COLOR, width: 1, scale: 'temp' });
      cols.push(() => st.temp);
    }
    const axes = [{ label: 'device time [s]' }];
    const scales = { x: { time: false } };
    if (showRate) { axes.push({ scale: 'y', label: 'rate [deg/s]' }); scales.y = {}; }
    if (showRes) {
      axes.push({ scale: 'res', label: 'rate − commanded [deg/s]', side: showRate ? 1 : 3, size: 70, grid: { show: !showRate } });
      scales.res = { range: (u, lo, hi) => (view.fit && st.resRange ? st.resRange : uPlot.rangeNum(lo ?? -1, hi ?? 1, 0.1, true)) };
    }
    if (view.temp) {
      axes.push({ scale: 'temp', label: 'gyro [°C]', side: 1, size: 55, grid: { show: false }, stroke: TEMP_COLOR });
      // at least 0.5 degC tall, so a steady temperature is a flat line, not noise blown up
      scales.temp = { range: (u, lo, hi) => (lo === null || hi === null ? [0, 1] : [Math.min(lo, (lo + hi) / 2 - 0.25), Math.max(hi, (lo + hi) / 2 + 0.25)]) };
    }
    st.cols = cols;
    st.resCols = resCols;
    st.data = () => cols.map((c) => c());
    plot = new uPlot({
      width: chartWidth(chartBox), height: 360, series, bands, scales, axes,
      legend: { live: false },
      hooks: { draw: [drawMarkers] },
    }, st.data(), chartBox);
    chartTitle.textContent = `${view.mode === 'rate' ? 'Rate [deg/s]' : view.mode === 'residual' ? 'Rate − commanded [deg/s]' : 'Rate and rate − commanded [deg/s]'}, ${st.historyText}`;
    window.fogrig.liveView = view.mode;
    describeFilters();
    dirty = true;
  }

  // Pauses (shaded, from a `pause` event to the next `resume`) and gaps (a dashed line at each
  // `gap` event), from the run's events; times are the events' t_s, the chart's x.
  function drawMarkers(u) {
    const { left, top, width, height } = u.bbox;
    const x0 = u.scales.x.min, x1 = u.scales.x.max;
    let gaps = 0, pauses = 0;
    if (x0 === null || x1 === null || !Number.isFinite(x0) || !Number.isFinite(x1)) return;
    const ctx = u.ctx;
    ctx.save();
    ctx.beginPath(); ctx.rect(left, top, width, height); ctx.clip();
    ctx.fillStyle = PAUSE_FILL;
    for (const [a, b] of st.pauses) {
      const e = b === null ? x1 : b;
      if (e < x0 || a > x1) continue;
      const p0 = u.valToPos(Math.max(a, x0), 'x', true), p1 = u.valToPos(Math.min(e, x1), 'x', true);
      ctx.fillRect(p0, top, Math.max(2, p1 - p0), height);
      pauses++;
    }
    ctx.strokeStyle = GAP_COLOR; ctx.lineWidth = 1.5; ctx.setLineDash([4, 3]);
    for (const t of st.gaps) {
      if (t < x0 || t > x1) continue;
      const p = u.valToPos(t, 'x', true);
      ctx.beginPath(); ctx.moveTo(p, top); ctx.lineTo(p, top + height); ctx.stroke();
      gaps++;
    }
    ctx.restore();
    window.fogrig.liveMarkers = { gaps, pauses };
  }

  function addRaw(r) {
    for (let k = 0; k < r.b.length; k++) {
      st.pos.set(r.b[k], st.pushed++);
      st.x.push(r.device_t_s ? r.device_t_s[k] : r.t_s[k]); st.min.push(r.min[k]); st.max.push(r.max[k]); st.cmd.push(r.cmd[k]);
      st.temp.push(r.temp_c ? r.temp_c[k] : null);
      for (let i = 0; i < st.labels.length; i++) {
        const p = st.pending.get(`${i}:${r.b[k]}`);
        st.f[i].push(p === undefined ? null : p);
        if (p !== undefined) st.pending.delete(`${i}:${r.b[k]}`);
      }
    }
  }
  function addFiltered(fmap) {
    for (const [label, d] of Object.entries(fmap || {})) {
      const i = st.labels.indexOf(label);
      if (i < 0) continue;
      for (let k = 0; k < d.b.length; k++) {
        const p = st.pos.get(d.b[k]);
        if (p === undefined) { if (st.pending.size < 5000) st.pending.set(`${i}:${d.b[k]}`, d.mean[k]); continue; }
        const idx = p - st.dropped;
        if (idx >= 0) st.f[i][idx] = d.mean[k];
      }
    }
  }
  function trim() {
    if (!st.x.length) return;
    const cut = st.x[st.x.length - 1] - st.history;
    let n = 0;
    while (n < st.x.length && st.x[n] < cut) n++;
    if (n === 0) return;
    for (const a of [st.x, st.min, st.max, st.cmd, st.temp, ...st.f]) a.splice(0, n);
    const t0 = st.x.length ? st.x[0] : cut;
    st.gaps = st.gaps.filter((t) => t >= t0);
    st.pauses = st.pauses.filter(([, b]) => b === null || b >= t0);
    // forget the positions of the dropped buckets
    for (const [b, p] of st.pos) if (p - st.dropped < n) st.pos.delete(b);
    st.dropped += n;
  }
  function showHead(msg) {
    const run = st.run;
    const p = msg.progress || st.progress;
    st.progress = p;
    const frac = p && p.run_elapsed_s !== null && p.run_left_s !== null && p.run_elapsed_s + p.run_left_s > 0 ? p.run_elapsed_s / (p.run_elapsed_s + p.run_left_s) : 0;
    head.replaceChildren(
      el('h2', {}, run ? `Run ${run.run_id}: ${run.plan_name} ` : 'No run yet ', badge(st.status), run ? el('span', {}, '  ', el('a', { href: `#/runs/${run.run_id}`, text: 'report' })) : null),
      p ? el('div', { id: 'progress' },
        el('div', {}, el('b', { text: `Step ${p.step_index + 1}/${p.step_count}` }), `  ${p.step}  `, el('span', { class: 'muted', text: `phase ${p.phase}` })),
        el('div', {}, `commanded ${fixed(p.commanded_dps)} °/s, measured ${fixed(p.measured_dps)} °/s · step left ${dur(p.step_left_s)} · run left ${dur(p.run_left_s)} · elapsed ${dur(p.run_elapsed_s)} (device time)`),
        el('div', { class: 'progress' }, el('div', { style: `width:${(100 * frac).toFixed(1)}%` })))
        : el('div', { class: 'muted', text: run ? 'waiting for progress' : 'waiting for `fogrig run ... --monitor`' }));
  }
  function showTable(axes) {
    tableBody.replaceChildren(...axes.map((a) => el('tr', { 'data-axis': a.axis },
      el('td', { text: a.axis }), el('td', { text: a.mode }), el('td', { class: 'num', text: fixed(a.rate_dps) }),
      el('td', { class: 'num', text: fixed(a.position_deg) }), el('td', { class: a.at_rate ? 'ok' : 'muted', text: a.at_rate ? 'yes' : 'no' }),
      el('td', { class: 'status' }, ...String(a.status_text).split('|').flatMap((p, i) => (i ? ['|', el('wbr'), p] : [p]))), el('td', { class: a.fault && a.fault !== 'NONE' ? 'error' : 'muted', text: a.fault }))));
    window.fogrig.tableUpdates++;
  }
  function showCounters(c) {
    const keys = ['frames', 'crc_errors', 'seq_gaps', 'missed', 'invalid', 'resync_bytes', 'samples_stored', 'store_queue_depth', 'store_queue_high_water', 'table_polls', 'table_errors', 'stalls', 'unplugs', 'reconnects'];
    counters.replaceChildren(...keys.flatMap((k) => [el('dt', { text: k }), el('dd', { 'data-counter': k, class: (k === 'crc_errors' || k === 'seq_gaps' || k === 'missed') && c[k] > 0 ? 'warning' : '', text: c[k] })]));
  }
  function addEvents(list) {
    for (const e of list || []) {
      // markers on the chart's time base (device time; host time for an older server)
      const at = Number.isFinite(e.device_t_s) ? e.device_t_s : e.t_s;
      if (e.kind === 'gap' && Number.isFinite(at)) st.gaps.push(at);
      const open = st.pauses.length && st.pauses[st.pauses.length - 1][1] === null;
      if (e.kind === 'pause' && !open && Number.isFinite(at)) st.pauses.push([at, null]);
      if (e.kind === 'resume' && open) st.pauses[st.pauses.length - 1][1] = at;
      // device time of the newest sample ("-" before the first), as `fogrig show` prints it
      events.prepend(el('div', { class: e.severity }, `${fixed(e.device_t_s, 3).padStart(10)} s  ${e.severity.padEnd(7)} ${e.kind.padEnd(10)} ${e.message}`));
    }
    while (events.childNodes.length > 300) events.lastChild.remove();
  }
  function apply(msg) {
    if (msg.type === 'snapshot' || !st) resetState(msg);
    if (msg.status) st.status = msg.status;
    addRaw(msg.raw || { b: [] });
    addFiltered(msg.filtered);
    trim();
    if (msg.table) showTable(msg.table);
    if (msg.counters) showCounters(msg.counters);
    addEvents(msg.events);
    showHead(msg);
    dirty = true;
    window.fogrig.liveUpdates++;
  }
  function redraw() {
    if (closed) return;
    if (dirty && plot && st) {
      dirty = false;
      const data = st.data();
      st.resRange = st.resCols.length ? robustRange(st.resCols.filter((c, k) => k < 2 || st.on[k - 2]).map((c) => data[c])) : null;
      plot.setData(data);
      const sc = plot.scales;
      window.fogrig.liveScales = Object.fromEntries(Object.entries(sc).filter(([, v]) => v.min !== null && v.max !== null).map(([k, v]) => [k, [v.min, v.max]]));
      window.fogrig.liveTemperature = st.temp.length ? st.temp[st.temp.length - 1] : null;
      window.fogrig.livePoints = st.x.length;
      chartBox.setAttribute('data-points', st.x.length);
    }
    requestAnimationFrame(redraw);
  }
  function connect() {
    const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/api/live`;
    ws = new WebSocket(url);
    ws.onopen = () => { conn.textContent = 'live: connected'; conn.className = 'conn ok'; };
    ws.onmessage = (ev) => apply(JSON.parse(ev.data));
    ws.onclose = () => {
      conn.textContent = 'live: disconnected, retrying'; conn.className = 'conn error';
      if (!closed) retry = setTimeout(connect, 2000);
    };
  }
  const onResize = () => plot && plot.setSize({ width: chartWidth(chartBox), height: 360 });
  window.addEventListener('resize', onResize);
  resetState({ run: null, status: 'idle', filtered: {} });
  showHead({});
  connect();
  requestAnimationFrame(redraw);
  return () => {
    closed = true;
    clearTimeout(retry);
    window.removeEventListener('resize', onResize);
    if (ws) { ws.onclose = null; ws.close(); }
    if (plot) plot.destroy();
    conn.textContent = '';
  };
}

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

function commandedAt(segments, xs) {
  // device time, as the chart's x axis (settle_start_t_ns is the host's)
  const marks = segments.filter((s) => s.settle_start_device_s !== null && s.settle_start_device_s !== undefined).map((s) => [s.settle_start_device_s, s.input_axis_rate_dps ?? 0]);
  const out = [];
  let k = -1;
  for (const x of xs) {
    while (k + 1 < marks.length && marks[k + 1][0] <= x) k++;
    out.push(k >= 0 ? marks[k][1] : null);
  }
  return out;
}

// x: device time of each bucket (the experiment's clock); the API selects by host time (t_s).
const deviceX = (s) => s.device_t_s || s.t_s;
function samplesData(s, segments) {
  const labels = Object.keys(s.filters || {});
  const x = deviceX(s);
  return [x, s.raw.min, s.raw.max, ...labels.map((l) => s.filters[l].mean), commandedAt(segments, x)];
}
// The host time [s] at device time `x` in a samples answer (its buckets carry both).
function hostAt(s, x) {
  const dx = deviceX(s);
  let i = 0;
  while (i + 1 < dx.length && dx[i + 1] <= x) i++;
  return s.t_s.length ? s.t_s[i] + (x - dx[i]) : x;
}

function renderReport(app, d, served) {
  const id = d.run_id;
  const info = d.run.run;
  const c = d.run.counters;
  app.append(el('div', { class: 'card', id: 'report-head' },
    el('h2', {}, `Run ${id}: ${info.plan_name} `, badge(info.status)),
    el('dl', { class: 'kv' },
      ...[['campaign', info.campaign || '-'], ['started (UTC)', info.started_at], ['ended (UTC)', info.ended_at || '- (running)'], ['reason', info.status_reason || '-'],
        ['software', `fogrig ${info.software_version} (git ${info.git_revision})`], ['gyro', `${fmt(info.gyro_rate_hz)} Hz`], ['samples', `${c.samples} (missed ${c.missed_frames}, invalid ${c.invalid}, suspect ${c.suspect})`],
        ['filters', d.run.filters.map((f) => `${f.filter} (${f.type}, ${f.source})`).join(', ') || '-'], ['segments', `${c.segments} (${c.segments_complete} complete)`],
        ['times', 'device time: seconds since the first sample on the gyro\'s clock']]
        .flatMap(([k, v]) => [el('dt', { text: k }), el('dd', { text: v })]),
      // A run and its resumptions are one logical run: listed together.
      ...(d.run.logical_run && d.run.logical_run.runs.length > 1 ? [el('dt', { text: 'logical run' }), el('dd', { id: 'logical-run' },
        ...d.run.logical_run.runs.flatMap((m, i) => [i ? ' · ' : '',
          served && m.run_id !== id ? el('a', { href: `#/runs/${m.run_id}`, text: `run ${m.run_id}` }) : el('b', { text: `run ${m.run_id}` }),
          ` ${m.status}${m.resume_of !== null ? `, resumes run ${m.resume_of}` : ''}, steps from ${m.first_step === null ? '-' : m.first_step + 1}, ${m.segments_complete}/${m.segments} segments complete`]),
        el('span', { class: 'muted', text: ' (one experiment: the calibration takes them together)' }))] : [])),
    el('div', {}, 'Export: ',
      served ? [el('a', { href: `/api/runs/${id}/samples.csv`, text: 'samples CSV (every sample)' }), ' · ', el('a', { href: `/api/runs/${id}`, text: 'run JSON' }), ' · '] : null,
      el('a', { href: '#', id: 'export-decimated', onclick: (e) => { e.preventDefault(); download(`run-${id}-plot.csv`, decimatedCsv(d.samples)); }, text: 'plotted (decimated) CSV' }))));

  // what each filter is (and is not): the registry's descriptions
  const described = d.run.filters.filter((f) => f.description);
  if (described.length)
    app.append(el('div', { class: 'card', id: 'filter-descriptions' }, el('h3', { text: 'Filters' }),
      el('dl', { class: 'kv' }, ...described.flatMap((f) => [el('dt', { text: `${f.filter} (${f.type})` }), el('dd', { text: f.description })]))));

  // raw / filtered with zoom
  const sBox = el('div', { id: 'samples-chart' });
  const sNote = el('div', { class: 'muted' });
  app.append(el('div', { class: 'card' }, el('h3', { text: 'Rate [deg/s]: raw min/max envelope, filters (bucket mean), commanded input-axis rate' }), sNote, sBox));
  if (d.samples.error) sNote.textContent = d.samples.error;
  else {
    const labels = Object.keys(d.samples.filters || {});
    const full = samplesData(d.samples, d.run.segments);
    let shown = d.samples;
    const note = (s) => { sNote.textContent = `${s.points} points, ${s.bucket_samples} sample(s) per point${s.decimated ? ' (min/max decimated)' : ''}; drag to zoom${served ? ' (re-reads the zoomed range)' : ''}, double-click to reset`; };
    note(d.samples);
    let zoomSeq = 0;
    const u = new uPlot({
      width: chartWidth(sBox), height: 380,
      series: [{}, { label: 'raw min', stroke: RAW_COLOR }, { label: 'raw max', stroke: RAW_COLOR }, ...labels.map((l, i) => ({ label: l, stroke: COLORS[i % COLORS.length], width: 1.5 })), { label: 'commanded', stroke: CMD_COLOR, dash: [6, 4] }],
      bands: [{ series: [2, 1], fill: 'rgba(152,162,179,0.35)' }],
      scales: { x: { time: false } }, axes: [{ label: 'device time [s]' }, { label: 'deg/s' }],
      hooks: {
        setSelect: [(pl) => {
          if (!served || pl.select.width < 5) return;
          const from = hostAt(shown, pl.posToVal(pl.select.left, 'x')), to = hostAt(shown, pl.posToVal(pl.select.left + pl.select.width, 'x'));
          const seq = ++zoomSeq;
          getJSON(`/api/runs/${id}/samples?from=${Math.max(0, from)}&to=${to}&max_points=2000`).then((s) => {
            if (seq !== zoomSeq || s.error) return;
            note(s);
            shown = s;
            pl.setData(samplesData(s, d.run.segments));
          });
        }],
      },
    }, full, sBox);
    legendTitles(u, (label) => (labels.includes(label) ? filterTooltip(label, d.run.filters.find((f) => f.filter === label)) : null));
    sBox.addEventListener('dblclick', () => { zoomSeq++; note(d.samples); shown = d.samples; u.setData(full); });
  }

  renderAllan(app, d.allan);
  renderSegments(app, d.segments, d.run.filters);
  renderCalibration(app, d.calibration);
  window.fogrig.reportRendered = true;
}

function errorCard(app, title, msg) {
  app.append(el('div', { class: 'card' }, el('h3', { text: title }), el('div', { class: 'muted', text: `not available: ${msg}` })));
}

function renderAllan(app, a) {
  if (!a || a.error) return errorCard(app, 'Allan deviation', a ? a.error : 'missing');
  const box = el('div', { id: 'allan-chart' });
  const t = a.terms || {};
  app.append(el('div', { class: 'card' },
    el('h3', { text: `Allan deviation (${a.kind}, ${a.signal}, n = ${a.n}, ${fmt(100 * a.confidence, 3)} % bounds) [deg/s]` }),
    el('div', { class: 'terms', id: 'allan-terms' },
      el('span', {}, el('b', { text: 'N ' }), `${fmt(t.N_deg_rt_h)} °/√h`), el('span', {}, el('b', { text: 'B ' }), `${fmt(t.B_deg_h)} °/h`),
      el('span', {}, el('b', { text: 'K ' }), `${fmt(t.K_deg_h15)} °/h^1.5`), el('span', { class: 'muted', text: `(method: ${a.method})` })),
    box));
  const tau = a.tau, lines = a.lines || [];
  const series = [{}, { label: 'ADEV', stroke: '#175cd3', paths: () => null, points: { show: true, size: 6, fill: '#175cd3' } },
    ...lines.map((l, i) => ({ label: `${l.term} fit`, stroke: COLORS[(i + 2) % COLORS.length], dash: [5, 3], width: 1.5 }))];
  const data = [tau, a.adev, ...lines.map((l) => tau.map((x) => l.coefficient * Math.pow(x, l.slope)))];
  const bars = (u) => { // confidence bars: adev_lo..adev_hi at each tau
    const ctx = u.ctx;
    ctx.save();
    ctx.strokeStyle = '#175cd3';
    ctx.lineWidth = 1;
    for (let i = 0; i < tau.length; i++) {
      const lo = a.adev_lo[i], hi = a.adev_hi[i];
      if (!(lo > 0) || !(hi > 0)) continue;
      const x = u.valToPos(tau[i], 'x', true), y0 = u.valToPos(lo, 'y', true), y1 = u.valToPos(hi, 'y', true);
      ctx.beginPath(); ctx.moveTo(x, y0); ctx.lineTo(x, y1); ctx.moveTo(x - 3, y0); ctx.lineTo(x + 3, y0); ctx.moveTo(x - 3, y1); ctx.lineTo(x + 3, y1); ctx.stroke();
    }
    ctx.restore();
  };
  const ys = [...a.adev, ...a.adev_lo, ...a.adev_hi].filter((v) => v > 0);
  new uPlot({
    width: chartWidth(box), height: 380, series,
    scales: { x: { time: false, distr: 3 }, y: { distr: 3, range: () => [Math.min(...ys) / 1.5, Math.max(...ys) * 1.5] } },
    axes: [{ label: 'τ [s]' }, { label: 'σ(τ) [deg/s]', size: 70 }],
    hooks: { draw: [bars] },
  }, data, box);
  box.setAttribute('data-points', tau.length);
  window.fogrig.allanPoints = tau.length;
}

function renderSegments(app, s, filters = []) {
  if (!s || s.error) return errorCard(app, 'Segments', s ? s.error : 'missing');
  const card = el('div', { class: 'card', id: 'segments' }, el('h3', { text: `Per-segment RMSE and convergence against the ${s.truth.used} truth [deg/s, s]` }));
  for (const name of s.series) {
    const info = filters.find((f) => f.filter === name);
    const note = name === 'raw' ? null : FILTER_NOTES[filterType(name, info)];
    card.append(el('h3', { text: info && info.type !== name ? `${name} (${info.type})` : name }),
      note ? el('div', { class: 'filter-note', 'data-note': name, text: `⚠ ${note.text}` }) : null,
      el('table', { 'data-series': name, ...(note ? { title: note.text } : {}) },
      el('thead', {}, el('tr', {}, ['seg', 'kind', 'label', 'commanded °/s', 'duration s', 'RMSE full', 'RMSE steady', 'T_conv s'].map((x) => el('th', { text: x })))),
      el('tbody', {}, s.segments.map((g) => {
        const m = g.metrics[name] || {};
        return el('tr', {}, el('td', { text: g.segment_index }), el('td', { text: g.kind }), el('td', { text: g.label || '' }), el('td', { class: 'num', text: fixed(g.commanded_dps) }),
          el('td', { class: 'num', text: fixed(g.duration_s, 1) }), el('td', { class: 'num', text: fmt(m.rmse_full) }), el('td', { class: 'num', text: fmt(m.rmse_steady) }),
          el('td', { class: 'num', text: m.t_conv_s === null || m.t_conv_s === undefined ? (m.conv_beyond_segment ? '> seg' : '-') : fixed(m.t_conv_s, 3) }));
      }))));
  }
  app.append(card);
}

function renderCalibration(app, cal) {
  if (!cal || cal.error) return errorCard(app, 'Scale-factor calibration', cal ? cal.error : 'missing');
  const r = cal.runs[0];
  const box = el('div', { id: 'calibration-chart' });
  const m = r.model;
  const pm = (v, sg, d = 4) => `${fmt(v, d)} ± ${fmt(sg, 3)}`;
  const t = r.temperature || {};
  const ss = r.single_slope || {};
  const lr = r.logical_run && r.logical_run.runs.length > 1 ? ` (logical run: runs ${r.logical_run.runs.join(', ')})` : '';
  const rows = [
    ['model', `${m}: ${r.model_description}`],
    ['scale factor', `${fmt(r.scale_factor, 9)} ± ${fmt(r.scale_factor_sigma_ppm, 3)} ppm  [${m}, (K+ + K-)/2]`],
    ['K+ / K-', r.scale_factor_positive === null ? '-' : `${pm(r.scale_factor_positive, r.scale_factor_positive_sigma, 9)} / ${pm(r.scale_factor_negative, r.scale_factor_negative_sigma, 9)}  [${m}]`],
    ['asymmetry', r.asymmetry_ppm === null ? '- (needs + and - rates)' : `${pm(r.asymmetry_ppm, r.asymmetry_sigma_ppm)} ppm  [${m}]`],
    ['bias', `${pm(r.bias_deg_h, r.bias_sigma_deg_h)} °/h (Earth's rate ${r.earth_rate_removed ? 'removed' : 'kept'}: ${fmt(r.earth_rate_deg_h)} °/h)  [${r.bias_source}, ${m}]`],
    ['temperature', t.coefficient_deg_h_per_c === null || t.coefficient_deg_h_per_c === undefined ? (t.ref_c === null || t.ref_c === undefined ? '-' : `no term (dwells span ${fmt(t.span_c, 3)} °C), bias at the mean ${fmt(t.ref_c)} °C`)
      : `${pm(t.coefficient_deg_h_per_c, t.coefficient_sigma_deg_h_per_c)} °/h/°C, ${t.used ? 'in the model' : 'not significant, left out'}; bias at ${fmt(t.ref_c)} °C`],
    ['nonlinearity', `${fmt(r.nonlinearity_ppm)} ppm FS (max), 1σ ${fmt(r.nonlinearity.sigma_ppm_fs)} ppm FS, noise floor ${fmt(r.nonlinearity.noise_ppm_fs)} ppm FS  [residuals of ${m}]`],
    ['single slope', `scale factor ${fmt(ss.scale_factor, 9)} ± ${fmt(ss.scale_factor_sigma_ppm, 3)} ppm, bias ${pm(ss.bias_deg_h, ss.bias_sigma_deg_h)} °/h, nonlinearity ${fmt(ss.nonlinearity_ppm)} ppm FS  [single-slope, for comparison]`],
    ['full scale', `${fmt(r.full_scale_dps)} °/s`],
    ['bias stability', `${fmt(r.bias_stability_deg_h)} °/h at τ = ${fmt(r.bias_stability_tau_s)} s (zero-rate dwells)`],
  ];
  app.append(el('div', { class: 'card', id: 'calibration' }, el('h3', { text: `Scale-factor calibration (IEEE Std 952 rate test, model ${m})${lr}` }),
    el('dl', { class: 'kv' }, ...rows.flatMap(([k, v]) => [el('dt', { text: k }), el('dd', { text: v, 'data-key': k })])),
    el('h3', { text: `Fit residuals [ppm of full scale] against the commanded rate: ${m} (the nonlinearity) and the single slope` }), box));
  const pts = r.segments.slice().sort((p, q) => p.commanded - q.commanded);
  new uPlot({
    width: chartWidth(box), height: 260,
    series: [{}, { label: `${m} residual ppm FS`, stroke: '#d92d20', paths: () => null, points: { show: true, size: 7, fill: '#d92d20' } },
      { label: 'single-slope residual ppm FS', stroke: '#98a2b3', paths: () => null, points: { show: true, size: 5, fill: '#98a2b3' } }],
    scales: { x: { time: false } }, axes: [{ label: 'commanded [deg/s]' }, { label: 'ppm FS', size: 60 }],
  }, [pts.map((p) => p.commanded), pts.map((p) => p.residual_ppm_fs), pts.map((p) => p.single_slope_residual_ppm_fs ?? null)], box);
}

function decimatedCsv(s) {
  if (!s || s.error) return '';
  const labels = Object.keys(s.filters || {});
  const lines = [['t_s', 'raw_min', 'raw_max', 'raw_mean', ...labels.map((l) => `${l}_mean`)].join(',')];
  for (let i = 0; i < s.t_s.length; i++) lines.push([s.t_s[i], s.raw.min[i], s.raw.max[i], s.raw.mean[i], ...labels.map((l) => s.filters[l].mean[i])].map((v) => (v === null ? '' : v)).join(','));
  return lines.join('\n') + '\n';
}

function download(name, text) {
  const a = el('a', { href: URL.createObjectURL(new Blob([text], { type: 'text/csv' })), download: name });
  document.body.append(a);
  a.click();
  a.remove();
}
