// fogrig monitor page: the live view (WebSocket /api/live): bench head, table, charts.
import uPlot from 'uplot';
import { COLORS, RAW_COLOR, CMD_COLOR, TEMP_COLOR, PAUSE_FILL, GAP_COLOR, FILTER_NOTES, filterType, filterTooltip, legendTitles, minus, robustRange, el, fmt, fixed, dur, statusClass, badge, getJSON, chartWidth } from './common.js';

// ---- live view ----------------------------------------------------------------------------
export function renderLive(app) {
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

