// wire_cost.mjs: what identity-free stimuli cost on the wire
// (server/README.md, Identity-free stimuli on the wire).
// Plays whole HITs (10 training + 100 test + 10 validation trials) on the
// demo's 27 MERL stimuli (static/stimuli/merl-metals, 298x298 gray PNG) with
// protocol.image_variants 4 (padded or not) and 0, fetching every image from its per-trial
// URL, and compares with the former static URLs (/stimuli/...png) that a
// browser cache would fetch once per stimulus. Reports bytes per HIT, image
// GET latency (p50/p99, ms) and the server's CPU time per image.
// Run: TRIAD_BIN=build/triad node tests/bench/wire_cost.mjs [HITS]
import { mkdtempSync, writeFileSync, readFileSync, rmSync, statSync } from 'node:fs';
import { tmpdir, loadavg } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { startServer, api, sleep } from '../integration/helpers.mjs';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const HITS = Number(process.argv[2] || 3);
const demo = JSON.parse(readFileSync(join(ROOT, 'config/demo.json'), 'utf8'));
const stimuli = demo.stimuli;
const training = stimuli.slice(0, 10).map((s, i) => ({ stimuli: [s.id, s.id, stimuli[(i + 13) % stimuli.length].id], pair: [0, 1] }));

const cpuMs = (pid) => {
  const f = readFileSync(`/proc/${pid}/stat`, 'utf8').split(') ')[1].split(' ');
  return ((Number(f[11]) + Number(f[12])) * 1000) / 100; // utime + stime, at 100 Hz
};
const pct = (xs, p) => { const s = [...xs].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(p * s.length))]; };

async function run(variants, padding = true) {
  const dir = mkdtempSync(join(tmpdir(), 'triad-wire-'));
  const config = join(dir, 'config.json');
  writeFileSync(config, JSON.stringify({
    name: 'wire-cost', listen: { address: '127.0.0.1', port: 0 }, database: join(dir, 'exp.db'),
    admin_token_env: 'TRIAD_TEST_TOKEN', static_dir: join(ROOT, 'static'), stimuli, training,
    protocol: { delay_ms: 0, training_trials: 10, training_max_errors: 10, test_trials: 100, validation_trials: 10, image_variants: variants, image_padding: padding },
    sampling: { selector: 'random', batch_size: 400, responses_per_triplet: 50, max_iterations: 2, seed: 5 },
  }));
  const t0 = Date.now();
  const srv = await startServer(config, { timeoutMs: 60000 });
  const startMs = Date.now() - t0;
  const pid = srv.proc.pid;
  const startCpu = cpuMs(pid); // decoding and encoding the variants, mostly
  const lat = [], staticLat = [];
  let bytes = 0, images = 0, cachedBytes = 0, cpuImg = 0;
  for (let h = 0; h < HITS; h++) {
    const s = await api(srv.url, 'POST', '/api/v1/sessions', { worker_id: `WIRE${variants}-${h}` });
    const session = s.json.session;
    const seen = new Set();
    for (;;) {
      const t = await api(srv.url, 'GET', `/api/v1/sessions/${session}/trial`); // attaches the admin truth
      if (t.json.state === 'done') break;
      const trial = t.json.trial;
      const c0 = cpuMs(pid);
      for (const u of trial.images) {
        const a = performance.now();
        const r = await fetch(`${srv.url}/${u}`);
        const buf = Buffer.from(await r.arrayBuffer());
        lat.push(performance.now() - a);
        bytes += buf.length;
        images++;
      }
      cpuImg += cpuMs(pid) - c0;
      for (const id of trial.stimuli) {
        const file = stimuli.find((x) => x.id === id).image;
        if (!seen.has(id)) { seen.add(id); cachedBytes += statSync(join(ROOT, 'static', file)).size; }
        if (staticLat.length < 3 * 120 * HITS) {
          const a = performance.now();
          await (await fetch(`${srv.url}/${file}`)).arrayBuffer();
          staticLat.push(performance.now() - a);
        }
      }
      const pair = trial.phase === 'training' ? [0, 1, 2].flatMap((p) => [0, 1, 2].filter((q) => q > p && trial.stimuli[p] === trial.stimuli[q]).map((q) => [p, q]))[0] || [0, 1] : [0, 1];
      await api(srv.url, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: trial.id, pair, rt_ms: 1 });
    }
  }
  const log = srv.stderr().match(/stimuli on the wire: .*/);
  await srv.stop();
  rmSync(dir, { recursive: true, force: true });
  return { variants, padding, startMs, startCpu, memory: log ? log[0] : '', bytesPerHit: bytes / HITS, cachedStaticBytesPerHit: cachedBytes / HITS,
    meanImage: bytes / images, p50: pct(lat, 0.5), p99: pct(lat, 0.99), staticP50: pct(staticLat, 0.5), staticP99: pct(staticLat, 0.99),
    serverCpuMsPerImage: cpuImg / images };
}

const load = loadavg().map((x) => x.toFixed(2)).join(' ');
const fileMean = stimuli.reduce((a, s) => a + statSync(join(ROOT, 'static', s.image)).size, 0) / stimuli.length;
console.log(`wire cost: ${HITS} HITs of 120 trials, 27 stimuli (mean file ${(fileMean / 1024).toFixed(1)} KiB), load ${load}`);
for (const [v, pad] of [[4, true], [4, false], [0, false]]) {
  const r = await run(v, pad);
  console.log(`image_variants ${v}${v ? ', image_padding ' + pad : ''}: ${r.memory}; start ${r.startMs} ms wall, ${r.startCpu.toFixed(0)} ms CPU`);
  console.log(`  per HIT: ${(r.bytesPerHit / 1048576).toFixed(2)} MiB over per-trial URLs (mean image ${(r.meanImage / 1024).toFixed(1)} KiB)` +
    ` vs ${(r.cachedStaticBytesPerHit / 1048576).toFixed(2)} MiB with cached static URLs (${(r.bytesPerHit / r.cachedStaticBytesPerHit).toFixed(1)}x)`);
  console.log(`  image GET: p50 ${r.p50.toFixed(2)} ms, p99 ${r.p99.toFixed(2)} ms (static file: p50 ${r.staticP50.toFixed(2)}, p99 ${r.staticP99.toFixed(2)});` +
    ` server CPU ${r.serverCpuMsPerImage.toFixed(3)} ms per image`);
}
await sleep(10);
