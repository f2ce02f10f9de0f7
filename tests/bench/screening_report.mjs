// screening_report.mjs DIR CELL SECONDS: one cell of tests/bench/screening.sh.
// Reads the simulator's summary (sim.json) and per-session log
// (sessions.tsv), the participants export and the responses export, and
// prints per worker type the sessions, the rejections (at training, at the
// end), the honest rejections per batch (a session's batch: the newest its
// test trials came from), the imagebots accepted per batch (with or without
// anchors), how often the agreement test was at full strength in sessions with
// and without anchors, the deciding statistics and the paid sessions per
// accepted one.
import fs from 'node:fs';

const [dir, cell, seconds] = process.argv.slice(2);
const csv = (f) => {
  const [head, ...rows] = fs.readFileSync(`${dir}/${f}`, 'utf8').trim().split(/\r?\n/);
  const cols = head.split(',');
  return rows.map((r) => Object.fromEntries(r.split(',').map((v, i) => [cols[i], v])));
};
const types = new Map(fs.readFileSync(`${dir}/sessions.tsv`, 'utf8').trim().split('\n')
  .filter(Boolean).map((l) => l.split('\t')).map(([w, t]) => [w, t]));
const parts = JSON.parse(fs.readFileSync(`${dir}/participants.json`, 'utf8')).participants;
const batchOf = new Map(), fromBatch1 = new Set();
for (const r of csv('responses.csv')) { // the newest batch a session drew from (anchors are older)
  if (r.kind === 'test' && r.batch !== '') batchOf.set(r.session, Math.max(batchOf.get(r.session) || 0, Number(r.batch)));
  if (r.kind === 'test' && r.batch === '1') fromBatch1.add(r.session);
}
const per = {};
// Sessions of adaptive batches the agreement test judged, with and without
// anchors: [judged, at full strength (agreement_min 3.09)].
const strength = { anchored: [0, 0], without: [0, 0] };
const honestByBatch = {};
const botsByBatch = {}; // imagebots past training: [sessions, accepted, without anchors, accepted without]
const decided = {};
let paid = 0, accepted = 0;
for (const p of parts) {
  const t = types.get(p.worker_id);
  if (!t || p.state !== 'done') continue;
  const o = per[t] ||= { sessions: 0, accepted: 0, training: 0, end: 0 };
  o.sessions++;
  if (p.outcome === 'accepted') o.accepted++;
  else if (p.outcome === 'rejected_training') o.training++;
  else if (p.outcome === 'rejected_validation') o.end++;
  // Paid: every session that submitted (accepted or rejected at the end;
  // a training rejection ends the HIT early, unpaid here).
  if (p.outcome === 'accepted' || p.outcome === 'rejected_validation') paid++;
  if (p.outcome === 'accepted') accepted++;
  if (p.outcome === 'rejected_validation') {
    const k = `${t}:${p.decided_by}`;
    decided[k] = (decided[k] || 0) + 1;
  }
  // The session's newest batch, and whether it had no anchors (test trials of
  // batch 1) although it drew from a later batch.
  const b = batchOf.get(String(p.session)) ?? 0;
  const bare = b > 1 && !fromBatch1.has(String(p.session));
  const sc = p.screening || {};
  if (b > 1 && typeof sc.agreement_min === 'number') {
    const k = bare ? strength.without : strength.anchored;
    k[0]++;
    if (sc.agreement_min >= 3.09 - 1e-9) k[1]++;
  }
  if (t === 'imagebot' && p.outcome !== 'rejected_training') {
    const h = botsByBatch[b] ||= [0, 0, 0, 0];
    h[0]++;
    h[2] += bare;
    if (p.outcome === 'accepted') {
      h[1]++;
      h[3] += bare;
    }
  }
  if (t === 'diligent') {
    const h = honestByBatch[b] ||= [0, 0];
    h[0]++;
    if (p.outcome !== 'accepted') h[1]++;
  }
}
const pct = (a, b) => (b ? (100 * a / b).toFixed(1) : '-').padStart(5);
for (const [t, o] of Object.entries(per))
  console.log(`${cell} ${t.padEnd(12)} sessions ${String(o.sessions).padStart(4)}  rejected ${pct(o.sessions - o.accepted, o.sessions)}%` +
    `  (training ${o.training}, end ${o.end})`);
if (Object.keys(botsByBatch).length)
  console.log(`${cell} imagebots accepted by batch (of them without anchors): ` +
    Object.entries(botsByBatch).map(([b, [n, a, bare, abare]]) => `b${b} ${a}/${n} (${abare}/${bare})`).join(', '));
if (cell.split(':')[1] === 'adaptive' && strength.anchored[0] + strength.without[0])
  console.log(`${cell} agreement test at full strength in batches 2+: with anchors ${strength.anchored[1]}/${strength.anchored[0]},` +
    ` without ${strength.without[1]}/${strength.without[0]}`);
const hb = Object.entries(honestByBatch).map(([b, [n, r]]) => `b${b} ${r}/${n}`).join(', ');
console.log(`${cell} honest rejected by batch: ${hb}; rejections decided by ${JSON.stringify(decided)};` +
  ` paid ${paid} for ${accepted} accepted (${(paid / Math.max(1, accepted)).toFixed(3)} per accepted); ${seconds} s`);
