// fogrig monitor page: what the live view and the report share (colours, DOM and number
// helpers, the legend's filter notes, JSON fetch).

export const COLORS = ['#d92d20', '#079455', '#7a5af8', '#f79009', '#0ba5ec', '#dd2590', '#475467'];
export const RAW_COLOR = '#98a2b3';
export const CMD_COLOR = '#101828';
export const TEMP_COLOR = '#b54708';
export const PAUSE_FILL = 'rgba(247,144,9,0.18)';
export const GAP_COLOR = '#d92d20';

// Where a filter's result would read as a bug, a note shown where the user meets the filter
// (the live legend's tooltip, the report's segment table). rwe-akfg: the seed paper's own Table 2
// (RWE-AKFG RMSE_steady up to 4.67 deg/s after steps) and docs/replication.md, "Table 2".
export const FILTER_NOTES = {
  'rwe-akfg': {
    short: 'does not follow steps',
    text: 'rwe-akfg does not follow rate steps: after a step it lags for seconds to minutes, so its RMSE after a step is far above the other filters and its T_conv often "> seg". '
      + 'This is the method, not a fault: the seed paper\'s own Table 2 shows it (RWE-AKFG RMSE_steady up to 4.67 deg/s after steps), and docs/replication.md (Table 2) reproduces it. '
      + 'Use it on static data; dfakf or cskf follow steps.',
  },
};
/// A label's filter type: from the run's record when known, else the label itself.
export const filterType = (label, info) => (info && info.type) || label;
export function filterTooltip(label, info) {
  const type = filterType(label, info);
  const note = FILTER_NOTES[type];
  return [`${label}${type !== label ? ` (${type})` : ''}`, info && info.description, note && `Note: ${note.text}`].filter(Boolean).join('\n\n');
}
/// Sets the title (tooltip) of uPlot's legend rows: titleOf(label) -> text or null.
export function legendTitles(u, titleOf) {
  for (const row of u.root.querySelectorAll('.u-legend tr.u-series')) {
    const lab = row.querySelector('.u-label');
    const t = lab ? titleOf(lab.textContent) : null;
    if (t) { row.title = t; row.setAttribute('data-tooltip', 'filter'); }
  }
}
export const minus = (a, b) => a.map((v, i) => (v === null || v === undefined || b[i] === null || b[i] === undefined ? null : v - b[i]));
/// The residual axis fitted to the noise: median +- 8 robust sigma (1.4826 MAD) of the values
/// in view, so that ramps and filter transients (a minority of the points) do not set the scale.
export function robustRange(arrays) {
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

// What the browser test reads (and a curious operator in the console).
window.fogrig = { livePoints: 0, liveUpdates: 0, tableUpdates: 0, allanPoints: 0, reportRendered: false };

export function el(tag, attrs = {}, ...children) {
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
export const fmt = (v, d = 4) => (v === null || v === undefined || Number.isNaN(v) ? '-' : typeof v === 'number' ? +v.toPrecision(d) + '' : String(v));
export const fixed = (v, d = 3) => (v === null || v === undefined || !Number.isFinite(v) ? '-' : v.toFixed(d));
export const dur = (s) => {
  if (s === null || s === undefined || !Number.isFinite(s)) return '-';
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return h ? `${h}h${String(m).padStart(2, '0')}m${String(r).padStart(2, '0')}s` : m ? `${m}m${String(r).padStart(2, '0')}s` : `${r}s`;
};
export const statusClass = (s) => (s === 'completed' ? 'ok' : s === 'running' ? 'warning' : s === 'idle' ? 'muted' : 'error');
export const badge = (s) => el('span', { class: `badge ${statusClass(s)}`, text: s });

export async function getJSON(url) {
  const r = await fetch(url);
  const j = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
  if (!r.ok) return { error: j.error || `HTTP ${r.status}` };
  return j;
}

export function chartWidth(container) {
  return Math.max(300, (container.clientWidth || 900) - 4);
}
