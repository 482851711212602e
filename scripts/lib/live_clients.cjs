// N WebSocket clients of the live monitor (/api/live) for scripts/soak: each connects (retrying
// while the monitor is not up yet, bounded), parses every update, and on SIGTERM the process
// prints one JSON line: per client messages, bytes, reconnects. Needs `ws` from the build's
// node_modules (NODE_PATH=build/<preset>/rig/web/node_modules).
const WebSocket = require('ws');
const [url, nArg] = process.argv.slice(2);
const n = Number(nArg || 5);
const clients = [];
for (let i = 0; i < n; i++) {
  clients.push({ messages: 0, bytes: 0, opens: 0, errors: 0, bad: 0, max_queue_depth: 0,
                 queue_high_water: 0, queue_capacity_note: 'rows' });
}
function connect(c, attempt) {
  const ws = new WebSocket(url);
  ws.on('open', () => { c.opens++; });
  ws.on('message', (d) => {
    c.messages++;
    c.bytes += d.length;
    let j = null;
    try { j = JSON.parse(d); } catch { c.bad++; }
    const k = j && j.counters;
    if (k) {
      c.max_queue_depth = Math.max(c.max_queue_depth, k.store_queue_depth || 0);
      c.queue_high_water = Math.max(c.queue_high_water, k.store_queue_high_water || 0);
    }
  });
  ws.on('error', () => { c.errors++; });
  ws.on('close', () => {
    // Not up yet, or the run ended: retry for a while (100 ms apart, at most 600 tries).
    if (attempt < 600) setTimeout(() => connect(c, attempt + 1), 100);
  });
}
clients.forEach((c) => connect(c, 0));
process.on('SIGTERM', () => {
  console.log(JSON.stringify({ url, clients }));
  process.exit(0);
});
