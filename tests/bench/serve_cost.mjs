// serve_cost.mjs: whether a trial's first GET costs the same whatever its
// kind (a validation repeat must not be told apart by its serving time).
// Starts `triad serve` on a 39-stimulus random study (40 test + 10
// validation trials, delay_ms 1, batches of 400 x 5), plays SESSIONS
// sessions (default 60) two at a time with consistent answers, times every
// first GET of an experiment trial from the client, then asks the responses
// export which trials were validation; prints the median, p90 and mean per
// kind and the validation/test ratio of the medians.  A benchmark: figures,
// not pass/fail.  Env: TRIAD_BIN, SESSIONS.
import { makeExperiment, startServer, admin, api, parseCsv, trainingPair, consistentPair } from '../integration/helpers.mjs';
import { loadavg } from 'node:os';

const SESSIONS = Number(process.env.SESSIONS || 60);
const exp = makeExperiment({
  n: 39,
  protocol: { delay_ms: 1, training_trials: 2, training_max_errors: 2, test_trials: 40, validation_trials: 10, image_variants: 0 },
  sampling: { selector: 'random', batch_size: 400, responses_per_triplet: 5, max_iterations: 5, seed: 3 },
});
const srv = await startServer(exp.config);
const times = new Map(); // `${worker} ${index}` -> ms
async function play(worker) {
  const s = (await api(srv.url, 'POST', '/api/v1/sessions', { worker_id: worker })).json.session;
  for (;;) {
    const t0 = process.hrtime.bigint();
    const r = await api(srv.url, 'GET', `/api/v1/sessions/${s}/trial`);
    const ms = Number(process.hrtime.bigint() - t0) / 1e6;
    if (r.json.state === 'done') return;
    const trial = r.json.trial;
    if (trial.phase === 'experiment') times.set(`${worker} ${trial.index}`, ms);
    await new Promise((res) => setTimeout(res, 2));
    const pair = trial.phase === 'training' ? trainingPair(trial) : consistentPair(trial);
    await api(srv.url, 'POST', `/api/v1/sessions/${s}/answer`, { trial_id: trial.id, pair, rt_ms: 1 });
  }
}
try {
  for (let i = 0; i < SESSIONS; i += 2) await Promise.all([play(`C${i}`), play(`C${i + 1}`)]);
  const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv')).text);
  const by = { test: [], validation: [] };
  for (const r of rows) {
    if (r.kind === 'training') continue;
    const ms = times.get(`${r.worker_id} ${Number(r.trial_index) - 2}`);
    if (ms !== undefined) by[r.kind].push(ms);
  }
  const stat = (xs) => {
    const s = [...xs].sort((a, b) => a - b);
    return { n: s.length, median: s[s.length >> 1], p90: s[Math.floor(0.9 * s.length)], mean: s.reduce((a, b) => a + b, 0) / s.length };
  };
  const t = stat(by.test), v = stat(by.validation);
  const f = (x) => `n ${x.n}, median ${x.median.toFixed(2)} ms, p90 ${x.p90.toFixed(2)} ms, mean ${x.mean.toFixed(2)} ms`;
  console.log(`load ${loadavg().map((x) => x.toFixed(1)).join(' ')}`);
  console.log(`test:       ${f(t)}`);
  console.log(`validation: ${f(v)}`);
  console.log(`validation/test medians: ${(v.median / t.median).toFixed(3)}`);
} finally {
  await srv.stop();
  exp.cleanup();
}
