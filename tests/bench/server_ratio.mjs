// server_ratio.mjs: the paid-session ratio of two server_adaptive.mjs runs of
// one cell: the sessions the first (adaptive) run had paid when its refits
// reached the error of the second (random) run's last refit, interpolated
// between refits, over the sessions the second had paid for that refit;
// "never" if it did not.  Refits only: the final embedding is solved to a
// tighter gap than the refits (1e-4 against 1e-3), which would favour
// whichever arm it ends.
//   node tests/bench/server_ratio.mjs ADAPTIVE.json RANDOM.json
import { readFileSync } from 'node:fs';

const [fa, fr] = process.argv.slice(2);
if (!fa || !fr) {
  console.error('usage: node tests/bench/server_ratio.mjs ADAPTIVE.json RANDOM.json');
  process.exit(2);
}
const load = (f) => {
  const j = JSON.parse(readFileSync(f, 'utf8').trim().split('\n').pop());
  if (!j.per_batch || !j.per_batch.length) throw new Error(`${f}: no per-batch refits`);
  return j.per_batch;
};
const a = load(fa), r = load(fr);
const target = r[r.length - 1].error, paid = r[r.length - 1].sessions;
let need = null;
for (let i = 0; i < a.length && need === null; i++) {
  if (a[i].error > target) continue;
  const prev = a[i - 1];
  const f = prev && prev.error > a[i].error ? (prev.error - target) / (prev.error - a[i].error) : 1;
  need = prev ? prev.sessions + f * (a[i].sessions - prev.sessions) : a[i].sessions;
}
console.log(JSON.stringify({ random_last_refit_error: target, random_sessions: paid, adaptive_last_refit_error: a[a.length - 1].error,
  adaptive_sessions: a[a.length - 1].sessions, adaptive_sessions_to_reach: need, paid_ratio: need === null ? 'never' : need / paid }));
