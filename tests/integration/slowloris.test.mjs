// slowloris.test.mjs: slow clients cannot lock others out (server/README.md,
// Hardening). 1,300 connections from 22 loopback addresses (at most 60 each)
// trickle one header byte every second, which resets MHD's idle timeout
// forever; the per-request deadline (listen.request_timeout_s) closes each of
// them, they reconnect, and meanwhile a normal client from 127.0.0.1 plays
// whole HITs. Everything stays on 127.0.0.0/8; every loop is bounded in count
// and time.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { makeExperiment, startServer, api, sleep, trainingPair, consistentPair } from './helpers.mjs';

const N_CONN = 1300, N_ADDR = 22, ATTACK_MS = 9000, DEADLINE_S = 3;

// The attacker: PORT N ADDRS MS. Prints "connected K" as sockets open and,
// on SIGTERM or after MS, "result {connects, lifetimes}" (ms from connect to
// the server closing each socket). Each slot reconnects at most 12 times.
const TRICKLER = `
import net from 'node:net';
const [port, n, nAddr, ms] = process.argv.slice(1).map(Number);
let stopped = false, connects = 0, connected = 0;
const lifetimes = [], socks = new Set();
function slot(i) {
  const localAddress = '127.0.0.' + (2 + (i % nAddr));
  let tries = 0;
  const connect = () => {
    if (stopped || tries++ >= 12) return;
    connects++;
    const s = net.connect({ host: '127.0.0.1', port, localAddress });
    socks.add(s);
    let timer = null, t0 = 0;
    s.on('connect', () => {
      if (++connected % 100 === 0) process.stdout.write('connected ' + connected + '\\n');
      t0 = Date.now();
      s.write('POST /api/v1/sessions HTTP/1.1\\r\\nHost: x\\r\\nContent-Type: application/json\\r\\n');
      timer = setInterval(() => s.write('X'), 1000); // a header line that never ends
    });
    s.on('error', () => {});
    s.on('close', () => {
      clearInterval(timer);
      socks.delete(s);
      if (stopped) return;
      if (t0) lifetimes.push(Date.now() - t0);
      setTimeout(connect, 50);
    });
  };
  connect();
}
for (let i = 0; i < n; i++) slot(i);
const finish = () => {
  if (stopped) return;
  stopped = true;
  for (const s of socks) s.destroy();
  process.stdout.write('result ' + JSON.stringify({ connects, lifetimes }) + '\\n', () => process.exit(0));
};
process.on('SIGTERM', finish);
setTimeout(finish, ms);
`;

test('1,300 trickling connections from 22 addresses do not slow a normal client', { timeout: 120000 }, async () => {
  const exp = makeExperiment({
    sampling: { max_iterations: 100000 },
    extra: { listen: { address: '127.0.0.1', port: 0, request_timeout_s: DEADLINE_S, max_connections_per_ip: 60 } },
  });
  const srv = await startServer(exp.config);
  const port = Number(new URL(srv.url).port);
  // The trickling clients run in a child process, so that their 1,300
  // sockets do not slow this process's event loop (the normal client).
  const attacker = spawn(process.execPath, ['--input-type=module', '-e', TRICKLER,
    String(port), String(N_CONN), String(N_ADDR), String(ATTACK_MS + 6000)], { stdio: ['ignore', 'pipe', 'inherit'] });
  let out = '';
  attacker.stdout.on('data', (d) => { out += d; });
  const attackerDone = new Promise((r) => attacker.once('exit', r));
  const connected = () => Number((out.match(/connected (\d+)\n(?![\s\S]*connected)/) || [0, 0])[1]);
  const latencies = [];
  let failures = 0, hits = 0, tStart = 0, lastEnd = 0, firstFailure = '';
  async function timed(method, path, body) {
    const t0 = performance.now();
    let r;
    try {
      r = await api(srv.url, method, path, body);
    } catch (e) {
      throw new Error(`${method} ${path}: ${e.message} (${e.cause?.code || e.cause?.message}), ${(t0 - lastEnd).toFixed(0)} ms after the previous reply`);
    }
    lastEnd = performance.now();
    latencies.push(performance.now() - t0);
    return r;
  }
  try {
    for (let i = 0; i < 500 && connected() < N_CONN; i++) await sleep(20);
    assert.ok(connected() >= N_CONN, `all ${N_CONN} trickling connections are open (${connected()})`);
    const until = Date.now() + ATTACK_MS;
    tStart = performance.now();
    for (let k = 0; k < 50 && Date.now() < until; k++) { // whole HITs, back to back
      const st = await timed('POST', '/api/v1/sessions', { worker_id: `NORMAL${k}` });
      if (st.status !== 201) { failures++; firstFailure ||= st.text; continue; }
      for (let step = 0; step < 20; step++) {
        const t = await timed('GET', `/api/v1/sessions/${st.json.session}/trial`);
        if (t.status !== 200) { failures++; firstFailure ||= t.text; break; }
        if (t.json.state === 'done') { hits++; break; }
        const trial = t.json.trial;
        await sleep(35); // delay_ms is 20
        const pair = trial.phase === 'training' ? trainingPair(trial) : consistentPair(trial);
        const a = await timed('POST', `/api/v1/sessions/${st.json.session}/answer`, { trial_id: trial.id, pair, rt_ms: 35 });
        if (a.status !== 200) { failures++; firstFailure ||= a.text; break; }
      }
    }
  } finally {
    attacker.kill('SIGTERM');
    await attackerDone;
  }
  try {
    const report = JSON.parse(out.match(/^result (.*)$/m)?.[1] || '{"connects":0,"lifetimes":[]}');
    const { connects, lifetimes } = report;
    latencies.sort((a, b) => a - b);
    const p = (q) => latencies[Math.min(latencies.length - 1, Math.floor(q * latencies.length))].toFixed(1);
    const lt = [...lifetimes].sort((a, b) => a - b);
    console.log(`# normal client: ${hits} HITs, ${latencies.length} requests, p50 ${p(0.5)} ms,`
      + ` p99 ${p(0.99)} ms, max ${latencies[latencies.length - 1].toFixed(1)} ms;`
      + ` ${connects} trickling connects, closed after a median ${lt[lt.length >> 1]} ms`);
    assert.equal(failures, 0, `every request of the normal client succeeded (${firstFailure})`);
    assert.ok(hits >= 2, `the normal client finished HITs (${hits})`);
    // A lockout shows as refused or timed-out requests; the 100 ms target is
    // for a quiet machine (the figures are in tests/README.md), this bound
    // for a shared, loaded one.
    assert.ok(latencies[latencies.length - 1] < 5000, `slowest request ${latencies[latencies.length - 1]} ms`);
    // The deadline, not the idle timeout, ended the trickling connections,
    // and they were held until then, not refused.
    assert.ok(lt.length >= N_CONN, `trickling connections closed by the server: ${lt.length}`);
    const median = lt[lt.length >> 1];
    assert.ok(median >= DEADLINE_S * 1000 - 200 && median < DEADLINE_S * 1000 + 2000, `median lifetime ${median} ms`);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
