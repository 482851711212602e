// fogrig monitor page: a run's report (from the JSON API, or inlined by `fogrig report`): the
// samples chart, the Allan, segments and calibration cards.
import uPlot from 'uplot';
import { COLORS, RAW_COLOR, CMD_COLOR, TEMP_COLOR, PAUSE_FILL, GAP_COLOR, FILTER_NOTES, filterType, filterTooltip, legendTitles, minus, robustRange, el, fmt, fixed, dur, statusClass, badge, getJSON, chartWidth } from './common.js';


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

export function renderReport(app, d, served) {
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

// A term with its 1-sigma error, or why it is not given (docs/analysis.md, "allan_json").
function termText(terms, sigmas, status, key, unit) {
  const v = (terms || {})[key];
  if (v === null || v === undefined) {
    const st = (status || {})[key];
    return st === 'unsupported' ? 'not identified (beyond the supported τ)' : st === 'rate_steps' ? 'not identified (rate steps)' : '-';
  }
  const s = (sigmas || {})[key];
  return `${fmt(v)}${s !== null && s !== undefined ? ` ± ${fmt(s, 2)}` : ''} ${unit}`;
}

function allanSource(a) {
  const seg = a.segment;
  if (a.source === 'rests' && seg) return `rest dwells (static data); the result: segment ${seg.segment_index}${a.logical_run && a.logical_run.runs.length > 1 ? ` of run ${seg.run_id}` : ''}, the longest`;
  if (a.source === 'segment' && seg) return `segment ${seg.segment_index} (${seg.kind}) dwell`;
  if (a.source === 'whole_run') return 'the whole run, rate steps included';
  return a.segment ? `segment ${a.segment.segment_index}` : 'the whole run';
}

function renderAllan(app, a) {
  if (!a || a.error) return errorCard(app, 'Allan deviation', a ? a.error : 'missing');
  const box = el('div', { id: 'allan-chart' });
  const t = a.terms || {};
  const stretches = a.stretch_count > 1 ? `, ${a.stretch_count} stretches cut at gaps (Allan sums pooled per stretch)` : '';
  const range = a.supported_tau_s ? `supported τ ${fmt(a.supported_tau_s.min)} … ${fmt(a.supported_tau_s.max)} s (edf ≥ 10)` : '';
  const rests = (a.rests || []).length ? el('table', { id: 'allan-rests' },
    el('thead', {}, el('tr', {}, ['rest', 'dwell s', 'n', 'stretches', 'N °/√h', 'B °/h', 'K °/h^1.5', 'R °/h²'].map((x) => el('th', { text: x })))),
    el('tbody', {}, a.rests.map((r) => el('tr', { 'data-segment': r.segment_index, class: r.longest ? 'longest' : '' },
      el('td', { text: `${a.logical_run && a.logical_run.runs.length > 1 ? `run ${r.run_id} ` : ''}segment ${r.segment_index}${r.longest ? ' (the result)' : ''}` }),
      el('td', { class: 'num', text: fixed(r.dwell_s, 1) }), el('td', { class: 'num', text: r.n }), el('td', { class: 'num', text: r.stretch_count }),
      ...[['N_deg_rt_h', ''], ['B_deg_h', ''], ['K_deg_h15', ''], ['R_deg_h2', '']].map(([k, u]) => el('td', { class: 'num', text: termText(r.terms, r.terms_sigma, r.terms_status, k, u) })))))) : null;
  app.append(el('div', { class: 'card', id: 'allan' },
    el('h3', { text: `Allan deviation (${a.kind}, ${a.signal}, ${allanSource(a)}, n = ${a.n}${stretches}, ${fmt(100 * a.confidence, 3)} % bounds) [deg/s]` }),
    ...(a.warnings || []).map((w) => el('div', { class: 'filter-note', 'data-warning': 'allan', text: `⚠ ${w}` })),
    el('div', { class: 'terms', id: 'allan-terms' },
      el('span', {}, el('b', { text: 'N ' }), termText(t, a.terms_sigma, a.terms_status, 'N_deg_rt_h', '°/√h')), el('span', {}, el('b', { text: 'B ' }), termText(t, a.terms_sigma, a.terms_status, 'B_deg_h', '°/h')),
      el('span', {}, el('b', { text: 'K ' }), termText(t, a.terms_sigma, a.terms_status, 'K_deg_h15', '°/h^1.5')), el('span', {}, el('b', { text: 'R ' }), termText(t, a.terms_sigma, a.terms_status, 'R_deg_h2', '°/h²')),
      el('span', { class: 'muted', text: `(method: ${a.method}; ± 1 σ; ${range})` })),
    box, rests));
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

