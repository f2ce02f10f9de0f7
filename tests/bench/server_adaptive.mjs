// server_adaptive.mjs: one cell of adaptive vs random through the real server.
// A `triad init` study on N stimuli named as the truth's ids (images are
// placeholders), served with a short delay, played to `converged` by
// `triad simulate --truth` (90% diligent at the given noise, 5% random, 5%
// inconsistent); then each batch's stored refit is scored on 20,000 random
// triplets against the noise-free truth, with the sessions paid so far (started
// by the time the batch it fitted completed).
//   node tests/bench/server_adaptive.mjs TRUTH.csv NOISE SELECTOR [SEED] [BATCHES]
// Prints one JSON line; server_ratio.mjs compares two.  Skips (exit 0) when the truth file is missing.
// Env: SAMPLING and PROTOCOL, JSON merged into the config's sampling and protocol; KEEP=1 keeps the study folder.
import { spawn, spawnSync, execFile } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { writeStimulus } from '../integration/png.mjs';

const [truth, noise, selector, seedArg = '1', batchesArg] = process.argv.slice(2);
if (!truth || !existsSync(truth)) {
  console.log(`server_adaptive: no truth file (${truth || 'none given'}): skipped`);
  process.exit(0);
}
const BIN = process.env.TRIAD_BIN || fileURLToPath(new URL('../../build/triad', import.meta.url));
const STATIC = fileURLToPath(new URL('../../static', import.meta.url));
const TOKEN = 'bench-token-0123456789abcdef';
const rows = readFileSync(truth, 'utf8').trim().split('\n').slice(1).map((l) => l.split(','));
const ids = rows.map((r) => r[0]), X = rows.map((r) => r.slice(2).map(Number)), n = ids.length;
const tmp = mkdtempSync(join(tmpdir(), 'server-adaptive-'));
const admin = async (url, p) => (await fetch(url + p, { headers: { authorization: 'Bearer ' + TOKEN } })).json();
try {
  mkdirSync(join(tmp, 'src'));
  const imgs = ids.map((id, i) => { const f = join(tmp, 'src', id + '.png'); writeStimulus(f, i, n, 16); return f; });
  const init = spawnSync(BIN, ['init', join(tmp, 'study'), '--static', STATIC, '--size', '16', '--stimuli', ...imgs], { encoding: 'utf8' });
  if (init.status !== 0) throw new Error(init.stderr);
  const cfgPath = join(tmp, 'study', 'config.json');
  const cfg = JSON.parse(readFileSync(cfgPath, 'utf8'));
  Object.assign(cfg.protocol, { delay_ms: 2 }, JSON.parse(process.env.PROTOCOL || '{}')); // PROTOCOL='{"delay_ms":60}': a slower crowd
  Object.assign(cfg.sampling, { selector, seed: Number(seedArg), final_cv: false });
  if (batchesArg) cfg.sampling.max_iterations = Number(batchesArg);
  Object.assign(cfg.sampling, JSON.parse(process.env.SAMPLING || '{}')); // a variant, e.g. SAMPLING='{"early_start":0}'
  cfg.listen.port = 0;
  cfg.admin_token_env = 'BENCH_TOKEN';
  writeFileSync(cfgPath, JSON.stringify(cfg, null, 2));
  const srv = spawn(BIN, ['serve', cfgPath], { env: { ...process.env, BENCH_TOKEN: TOKEN }, stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  const url = await new Promise((res, rej) => {
    srv.stdout.on('data', (d) => { out += d; const m = out.match(/listening on (http:\/\/[^\s]+)/); if (m) res(m[1]); });
    srv.once('exit', (c) => rej(new Error('server exited ' + c)));
  });
  let log = '';
  srv.stderr.on('data', (d) => { log += d; });
  const per = cfg.protocol.test_trials;
  const workers = Math.ceil(cfg.sampling.max_iterations * cfg.sampling.batch_size * cfg.sampling.responses_per_triplet / per * 2.2);
  const t0 = Date.now();
  await new Promise((res) => execFile(BIN, ['simulate', url, '--workers', String(workers), '--type', 'diligent:0.9,random:0.05,inconsistent:0.05',
    '--truth', truth, '--noise', noise, '--concurrency', '4', '--seed', seedArg, '--quiet'],
  { env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN }, maxBuffer: 1 << 26 }, () => res()));
  for (let i = 0; i < 1200; i++) {
    const s = await admin(url, '/api/v1/admin/status');
    if (s.experiment.state === 'converged') break;
    await new Promise((r) => setTimeout(r, 500));
  }
  const st = await admin(url, '/api/v1/admin/status');
  const batches = (await admin(url, '/api/v1/admin/batches')).batches;
  const emb = await admin(url, '/api/v1/admin/embedding');
  // 20,000 random triplets, noise-free labels (3,000 read a 5% error to
  // +-0.4 pp, more than the arms differ by).
  let sd = 99;
  const rnd = () => ((sd = (sd * 48271) % 2147483647) / 2147483647);
  const held = [];
  while (held.length < 20000) {
    const a = Math.floor(rnd() * n), b = Math.floor(rnd() * n), c = Math.floor(rnd() * n);
    if (a !== b && b !== c && a !== c) held.push([a, b, c]);
  }
  const close = (P, [a, b, c]) => {
    const d = (i, j) => P[i].reduce((s, v, k) => s + (v - P[j][k]) ** 2, 0);
    const x = [d(a, b), d(a, c), d(b, c)];
    return x.indexOf(Math.min(...x));
  };
  const labels = held.map((t) => close(X, t));
  const err = (e) => {
    const P = ids.map((id) => e.coordinates[id]);
    return held.filter((t, q) => close(P, t) !== labels[q]).length / held.length;
  };
  // Paid sessions at each refit: those started by the time the batch it
  // fitted completed (the refit stored on batch i fits batches 1..i-1).
  const started = (await admin(url, '/api/v1/admin/participants')).participants.map((p) => Date.parse(p.started_at));
  const doneAt = new Map(batches.map((b) => [b.index, Date.parse(b.completed_at)]));
  const paid = (i) => started.filter((t) => t <= doneAt.get(i)).length;
  const per_batch = batches.filter((b) => b.embedding).map((b) => ({ batch: b.index - 1, selector: b.selector, fallback: b.fallback, dims: b.embedding.dims, lambda: b.embedding.lambda, responses: b.embedding.responses, sessions: paid(b.index - 1), error: err(b.embedding),
    chosen_early: b.metrics?.schedule?.early ?? null, chosen_on_share: b.metrics?.schedule?.batch_share ?? null }));
  console.log(JSON.stringify({ n, noise: Number(noise), selector, seed: Number(seedArg), seconds: (Date.now() - t0) / 1000, state: st.experiment.state,
    participants: st.participants, responses_accepted: st.responses_accepted, test_trials_served_unused: st.test_trials_served_unused,
    final: emb.final ? { dims: emb.final.dims, lambda: emb.final.lambda, responses: emb.final.responses, sessions: started.length, error: err(emb.final) } : null, per_batch }));
  srv.kill('SIGTERM');
} finally {
  if (process.env.KEEP) console.error(`kept ${tmp}`); else rmSync(tmp, { recursive: true, force: true });
}
