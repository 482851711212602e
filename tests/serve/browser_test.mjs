// The monitor in a real browser: headless Chromium (Debian's) driven by playwright-core.
//   1. a database with one run (fogrig-make-run), a monitor with a live feed on 127.0.0.1:0;
//   2. the live page connects, its plotted point count grows, the table state updates;
//   3. the runs list and a run's report render (the Allan plot with points);
//   4. `fogrig report` writes a file that renders the same report from file:// (no server);
//   5. the live chart's residual view, temperature and pause/gap markers on fogrig-live-demo
//      (whose feed has them at known times);
//   6. the Table card shows all its columns at 1400 px; rwe-akfg's note in the legend's tooltip
//      and the report's segment table; the report's per-filter tables differ in the order
//      fogrig-make-run's filter stand-ins (low-pass, tau = 0.01 s * 2^f) dictate.
// A screenshot of each page goes to --artifacts. Every wait is bounded; children are killed by
// pid on exit. Prints "N passed, N failed".
//
// The live feed is the real thing: `fogrig run experiments/demo.toml --mock --monitor` (the mock
// bench at --speed 2, so the run lasts about 30 s), recording into the same database as run 2.
// tests/tools/fogrig-live-demo (a Monitor fed with synthetic LiveSink calls) can stand in for
// it when working on the page alone.
import { spawn, spawnSync } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import readline from 'node:readline';

const arg = (name) => {
  const i = process.argv.indexOf(name);
  if (i < 0 || i + 1 >= process.argv.length) throw new Error(`browser_test: missing ${name}`);
  return process.argv[i + 1];
};
const binDir = path.resolve(arg('--bin'));
const modules = path.resolve(arg('--modules'));
const chromiumPath = arg('--chromium');
const source = path.resolve(arg('--source'));
const artifacts = path.resolve(arg('--artifacts'));
const require = createRequire(path.join(modules, 'noop.js'));
const { chromium } = require('playwright-core');
const bin = (n) => path.join(binDir, n);

const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'fogrig-browser-'));
const db = path.join(tmp, 'runs.db');
fs.mkdirSync(artifacts, { recursive: true });
const LIVE_COMMAND = [bin('fogrig'), 'run', path.join(source, 'experiments/demo.toml'), '--mock', '--speed', '2', '--db', db, '--monitor', '127.0.0.1:0', '-q'];

const children = [];
let browser = null;
let passed = 0, failed = 0;
function cleanup() {
  for (const c of children) if (c.exitCode === null) { try { process.kill(c.pid, 'SIGKILL'); } catch {} }
  fs.rmSync(tmp, { recursive: true, force: true });
}
process.on('exit', cleanup);

async function check(name, fn) {
  try {
    await fn();
    passed++;
    console.log(`[  OK  ] ${name}`);
  } catch (e) {
    failed++;
    console.log(`[ FAIL ] ${name}: ${e.message}`);
  }
}
function assert(cond, msg) { if (!cond) throw new Error(msg); }

/// Starts argv, resolves with the URL from its "READY <url>" (fogrig serve, fogrig-live-demo) or
/// "monitor: <url>" (fogrig run --monitor) line (at most 20 s).
function startServer(argv) {
  return new Promise((resolve, reject) => {
    const c = spawn(argv[0], argv.slice(1), { stdio: ['ignore', 'pipe', 'inherit'] });
    children.push(c);
    const timer = setTimeout(() => reject(new Error(`${argv[0]}: no READY line in 20 s`)), 20000);
    c.on('exit', (code) => reject(new Error(`${argv[0]} exited with ${code} before READY`)));
    readline.createInterface({ input: c.stdout }).on('line', (line) => {
      const m = line.match(/^(?:READY|monitor:) (\S+)/);
      if (m) { clearTimeout(timer); resolve(m[1]); }
    });
  });
}

try {
  const mk = spawnSync(bin('fogrig-make-run'), ['--db', db, '--plan', path.join(source, 'experiments/demo.toml'), '--seed', '5'], { encoding: 'utf8', timeout: 120000 });
  assert(mk.status === 0, `fogrig-make-run failed: ${mk.stderr}`);
  const url = await startServer(LIVE_COMMAND);
  console.log(`monitor at ${url}`);
  browser = await chromium.launch({ executablePath: chromiumPath, args: ['--no-sandbox', '--disable-gpu'] });
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });

  await check('live page connects and its plotted point count grows', async () => {
    await page.goto(`${url}#/live`);
    await page.waitForFunction(() => window.fogrig.livePoints > 0, null, { timeout: 15000 });
    const n1 = await page.evaluate(() => window.fogrig.livePoints);
    await page.waitForFunction((n) => window.fogrig.livePoints > n, n1, { timeout: 15000 });
    const n2 = await page.evaluate(() => window.fogrig.livePoints);
    assert(n2 > n1, `points ${n1} -> ${n2}`);
    assert((await page.textContent('#conn')).includes('connected'), 'connection indicator');
    // The chart's time base is device time, and says so.
    assert((await page.textContent('#live-title')).includes('device time'), 'live time base');
  });
  await check('live table state updates', async () => {
    await page.waitForSelector('#table-state tr[data-axis="1"]', { timeout: 10000 });
    const u1 = await page.evaluate(() => window.fogrig.tableUpdates);
    await page.waitForFunction((n) => window.fogrig.tableUpdates > n + 3, u1, { timeout: 10000 });
    const rows = await page.$$eval('#table-state tr', (r) => r.map((x) => x.children[1].textContent));
    const modes = ['OFF', 'POSITION', 'RELATIVE_POSITION', 'RATE', 'SINE', 'PROFILE', 'HOME'];
    assert(rows.length === 3 && modes.includes(rows[0]), `table rows ${JSON.stringify(rows)}`);
    const frames = await page.textContent('[data-counter="frames"]');
    assert(Number(frames) > 0, `frames counter ${frames}`);
    assert((await page.textContent('#progress')).includes('Step'), 'progress shown');
  });
  await check('filter toggle hides a series', async () => {
    await page.uncheck('input[data-filter="ckf"]');
    assert(!(await page.isChecked('input[data-filter="ckf"]')), 'unchecked');
    await page.check('input[data-filter="ckf"]');
  });
  await check('Table card shows its status and fault columns at 1400 px', async () => {
    const vw = await page.evaluate(() => window.innerWidth);
    assert(vw === 1400, `viewport ${vw}`);
    const r = await page.evaluate(() => {
      const card = document.getElementById('table-state').closest('.card');
      const box = card.getBoundingClientRect();
      const cells = [...card.querySelectorAll('tr')].flatMap((tr) => [tr.children[5], tr.children[6]]);
      const out = cells.filter((c) => { const b = c.getBoundingClientRect(); return b.right > box.right - 1 || b.left < box.left || b.width < 10; }).map((c) => c.textContent);
      return { cut: out, cells: cells.length, scroll: card.scrollWidth, client: card.clientWidth, head: [...card.querySelectorAll('th')].map((t) => t.textContent) };
    });
    assert(r.cells === 8 && r.head[5] === 'status' && r.head[6] === 'fault', `columns ${JSON.stringify(r)}`);
    assert(r.cut.length === 0, `cut off at 1400 px: ${JSON.stringify(r.cut)} (card scrollWidth ${r.scroll} > clientWidth ${r.client})`);
    assert(r.scroll <= r.client, `the Table card scrolls sideways: scrollWidth ${r.scroll} > clientWidth ${r.client}`);
  });
  await check('live legend tooltip says rwe-akfg does not follow steps', async () => {
    // the description comes from the run's record (/api/runs/ID): wait for it
    await page.waitForFunction(() => (window.fogrig.liveTooltips?.['rwe-akfg'] || '').includes('random-weighting'), null, { timeout: 10000 });
    const tip = await page.getAttribute('label[data-filter-label="rwe-akfg"]', 'title');
    assert(/does not follow rate steps/.test(tip) && /Table 2/.test(tip), `toggle tooltip: ${tip}`);
    assert((await page.textContent('label[data-filter-label="rwe-akfg"]')).includes('does not follow steps'), 'visible mark');
    const legend = await page.$$eval('#live-chart .u-legend tr.u-series', (rows) => rows.map((r) => [r.querySelector('.u-label')?.textContent, r.title]));
    const row = legend.find(([l]) => l === 'rwe-akfg');
    assert(row && /does not follow rate steps/.test(row[1]), `uPlot legend row: ${JSON.stringify(legend)}`);
    const ckf = legend.find(([l]) => l === 'ckf');
    assert(ckf && !/does not follow/.test(ckf[1]), `ckf tooltip carries the note: ${ckf && ckf[1]}`);
  });
  await check('live chart shows the gyro temperature and switches to the residual view', async () => {
    await page.waitForFunction(() => Number.isFinite(window.fogrig.liveTemperature), null, { timeout: 10000 });
    await page.check('input[data-view="residual"]');
    await page.waitForFunction(() => window.fogrig.liveView === 'residual' && window.fogrig.liveScales?.res, null, { timeout: 5000 });
    const sc = await page.evaluate(() => window.fogrig.liveScales);
    assert(!sc.y, `rate scale still shown in the residual view: ${JSON.stringify(sc)}`);
    assert(sc.temp && sc.temp[0] <= sc.temp[1], `temperature scale ${JSON.stringify(sc)}`);
    const span = sc.res[1] - sc.res[0];
    assert(span > 0 && span < 2, `residual axis span ${span} deg/s (fitted to the noise, not to +-50 deg/s)`);
    await page.check('input[data-view="rate"]');
    await page.waitForFunction(() => window.fogrig.liveView === 'rate' && window.fogrig.liveScales?.y && !window.fogrig.liveScales.res, null, { timeout: 5000 });
  });
  await page.screenshot({ path: path.join(artifacts, 'monitor-live.png') });
  // leave the live page: the run (and its monitor) ends while the checks below run, and the
  // page's reconnect attempts would be console errors
  await page.goto('about:blank');

  // The live chart's views and markers against fogrig-live-demo: 2 s steps 0, 10, -10, 50, -50, 0
  // deg/s at 1 kHz, a gap event at 4 s and a pause from 8 s to 9 s in every 12 s cycle.
  // (announced as run 1, which the database holds, so the page's /api/runs/1 look-up succeeds)
  const demoUrl = await startServer([bin('fogrig-live-demo'), '--listen', '127.0.0.1:0', '--db', db, '--step-s', '2', '--run-id', '1']);
  const demo = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  demo.on('pageerror', (e) => pageErrors.push(e.message));
  demo.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
  await check('live chart marks pauses and gaps', async () => {
    await demo.goto(`${demoUrl}#/live`);
    await demo.waitForFunction(() => window.fogrig.liveMarkers?.gaps >= 1 && window.fogrig.liveMarkers?.pauses >= 1, null, { timeout: 25000 });
  });
  await check('residual axis fits the noise while the rate axis spans the steps', async () => {
    await demo.check('input[data-view="both"]');
    // after the +-50 deg/s steps (t > 10 s): the rate axis spans 100 deg/s, the residuals'
    // transients too, but the fitted residual axis shows the 0.05 deg/s noise
    await demo.waitForFunction(() => { const s = window.fogrig.liveScales; return s?.y && s?.res && s.y[1] - s.y[0] > 90; }, null, { timeout: 25000 });
    const sc = await demo.evaluate(() => window.fogrig.liveScales);
    const span = sc.res[1] - sc.res[0];
    assert(span > 0.1 && span < 3, `fitted residual axis span ${span} deg/s, rate axis ${JSON.stringify(sc.y)}`);
    // the feed's temperature is within 25 +- 0.3 degC; the axis is its range, at least 0.5 tall
    const tspan = sc.temp[1] - sc.temp[0];
    assert(sc.temp[0] >= 24.45 && sc.temp[1] <= 25.55 && tspan >= 0.5 - 1e-9 && tspan <= 0.6 + 1e-9, `temperature axis ${JSON.stringify(sc.temp)}`);
    await demo.uncheck('input[data-view="fit"]');
    await demo.waitForFunction(() => { const s = window.fogrig.liveScales; return s?.res && s.res[1] - s.res[0] > 20; }, null, { timeout: 5000 });
  });
  await demo.screenshot({ path: path.join(artifacts, 'monitor-live-demo.png') });
  await demo.close();

  // The stored runs through `fogrig serve` (the live run may have ended, and its monitor with it).
  const served = await startServer([bin('fogrig'), 'serve', '--db', db, '--listen', '127.0.0.1:0']);
  console.log(`fogrig serve at ${served}`);
  await check('runs list shows the recorded run', async () => {
    await page.goto(`${served}#/runs`);
    await page.waitForSelector('#runs tr[data-run="1"]', { timeout: 10000 });
    assert((await page.textContent('#runs tr[data-run="1"]')).includes('completed'), 'status');
  });
  await page.screenshot({ path: path.join(artifacts, 'monitor-runs.png') });

  await check('report renders its Allan plot, segments and calibration', async () => {
    await page.goto(`${served}#/runs/1`);
    await page.waitForFunction(() => window.fogrig.reportRendered, null, { timeout: 30000 });
    const pts = await page.evaluate(() => window.fogrig.allanPoints);
    assert(pts > 3, `allan points ${pts}`);
    assert(await page.$('#allan-chart canvas'), 'allan canvas');
    assert(await page.$('#samples-chart canvas'), 'samples canvas');
    assert(await page.$('#segments table'), 'segments table');
    assert(await page.$('#calibration-chart canvas'), 'calibration residual plot');
    // Issue 16: every number says which model gave it; asymmetry with its +-; bias stability
    // with its averaging time; the time base is said.
    const cal = await page.textContent('#calibration');
    assert(cal.includes('[ieee952-two-slope'), `calibration model labels: ${cal}`);
    assert(/asymmetry[-0-9.e+]+ ± [0-9.e+]+ ppm/.test(cal), `asymmetry +-: ${cal}`);
    assert(cal.includes('single-slope, for comparison'), 'single slope labelled');
    assert(/τ = [0-9.]+ s/.test(cal), `bias stability tau: ${cal}`);
    assert((await page.textContent('#report-head')).includes('device time'), 'time base said');
  });
  await check('report: rwe-akfg\'s segment table says it does not follow steps', async () => {
    const note = await page.textContent('#segments [data-note="rwe-akfg"]');
    assert(/does not follow rate steps/.test(note) && /docs\/replication\.md/.test(note), `note: ${note}`);
    assert((await page.$$('#segments [data-note]')).length === 1, 'a note on another series');
  });
  await check('report: the per-filter segment tables differ as the filters do', async () => {
    const run = await (await fetch(`${served}api/runs/1`)).json();
    const labels = run.filters.map((f) => f.filter); // plan order: fogrig-make-run's tau order
    assert(labels.length >= 3, `filters ${labels}`);
    const tables = await page.$$eval('#segments table[data-series]', (ts) => ts.map((t) => ({
      name: t.getAttribute('data-series'),
      rows: [...t.querySelectorAll('tbody tr')].map((r) => [...r.children].map((c) => c.textContent)) })));
    const by = Object.fromEntries(tables.map((t) => [t.name, t.rows]));
    assert(JSON.stringify(Object.keys(by)) === JSON.stringify(['raw', ...labels]), `tables ${Object.keys(by)}`);
    const metric = (rows) => rows.map((r) => r.slice(5).join('|'));
    for (let i = 0; i < labels.length; i++)
      for (let j = i + 1; j < labels.length; j++)
        assert(JSON.stringify(metric(by[labels[i]])) !== JSON.stringify(metric(by[labels[j]])), `${labels[i]} and ${labels[j]} tables are identical`);
    // per filter, the median over the segments after the first (each follows a step)
    const median = (v) => { const s = v.filter(Number.isFinite).sort((a, b) => a - b); return s.length ? s[s.length >> 1] : NaN; };
    const col = (name, k) => median(by[name].slice(1).map((r) => Number(r[k])));
    const full = labels.map((l) => col(l, 5)), steady = labels.map((l) => col(l, 6)), tconv = labels.map((l) => col(l, 7));
    const msg = `RMSE_full ${full}, RMSE_steady ${steady}, T_conv ${tconv} for ${labels}`;
    for (let i = 1; i < labels.length; i++) {
      assert(full[i] > full[i - 1], `RMSE_full must grow with the stand-in's tau: ${msg}`);
      assert(steady[i] < steady[i - 1], `RMSE_steady must fall with the stand-in's tau: ${msg}`);
      assert(tconv[i] > tconv[i - 1], `T_conv must grow with the stand-in's tau: ${msg}`);
    }
    assert(col('raw', 6) > steady[0], `raw RMSE_steady ${col('raw', 6)} must exceed every filter's: ${msg}`);
  });
  await page.screenshot({ path: path.join(artifacts, 'monitor-report.png'), fullPage: true });

  await check('fogrig report writes a self-contained file that renders offline', async () => {
    const out = path.join(tmp, 'report.html');
    const r = spawnSync(bin('fogrig'), ['report', '1', '--db', db, '--out', out], { encoding: 'utf8', timeout: 120000 });
    assert(r.status === 0, `fogrig report: ${r.stderr}`);
    const html = fs.readFileSync(out, 'utf8');
    assert(!/src=["']http|href=["']http/.test(html), 'no external references');
    const offline = await browser.newPage({ viewport: { width: 1400, height: 900 } });
    const requests = [];
    offline.on('request', (q) => { if (!q.url().startsWith('file:') && !q.url().startsWith('data:') && !q.url().startsWith('blob:')) requests.push(q.url()); });
    offline.on('pageerror', (e) => pageErrors.push(e.message));
    await offline.goto(`file://${out}`);
    await offline.waitForFunction(() => window.fogrig.reportRendered, null, { timeout: 30000 });
    assert((await offline.evaluate(() => window.fogrig.allanPoints)) > 3, 'allan points offline');
    assert(requests.length === 0, `network requests: ${requests.join(' ')}`);
    assert(/does not follow rate steps/.test(await offline.textContent('#segments [data-note="rwe-akfg"]')), 'rwe-akfg note offline');
    await offline.screenshot({ path: path.join(artifacts, 'report-file.png'), fullPage: true });
  });
  await check('no errors in the page', async () => {
    assert(pageErrors.length === 0, pageErrors.join(' | '));
  });
} catch (e) {
  failed++;
  console.log(`[ FAIL ] setup: ${e.message}`);
} finally {
  if (browser) await browser.close();
  cleanup();
}
console.log(`screenshots in ${artifacts}`);
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
