// admin.test.mjs: the monitoring endpoints and every export against a real
// `triad serve` with sessions played over HTTP; 401s without the token, and
// the failed attempt logged without the token; backup download + restore.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { makeExperiment, startServer, admin, playSession, parseCsv, TOKEN, STIMULI } from './admin_helpers.mjs';

const CONTRACT = 'session,worker_id,assignment_id,hit_id,batch,trial_index,kind,stimulus_0,stimulus_1,stimulus_2,chosen_a,chosen_b,odd,rt_ms,served_at,answered_at,outcome,rejected'.split(',');
const ISO_MS = /^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$/;

let exp, srv;
const outcomes = {};

before(async () => {
  exp = makeExperiment();
  srv = await startServer(exp.cfgPath);
  // Two accepted, one failing training, one failing validation, one still running.
  outcomes.good1 = (await playSession(srv.base, 'W-GOOD-1', 'good')).outcome;
  outcomes.good2 = (await playSession(srv.base, 'W-GOOD-2', 'good')).outcome;
  outcomes.train = (await playSession(srv.base, 'W-TRAIN', 'bad_training')).outcome;
  outcomes.incons = (await playSession(srv.base, 'W-INCONS', 'inconsistent')).outcome;
  await playSession(srv.base, 'W-RUNNING', 'quit', { quitAfter: 5 });
});

after(async () => {
  if (srv) await srv.stop();
  if (exp) exp.cleanup();
});

test('the played sessions end as intended', () => {
  assert.equal(outcomes.good1, 'accepted');
  assert.equal(outcomes.good2, 'accepted');
  assert.equal(outcomes.train, 'rejected_training');
  assert.equal(outcomes.incons, 'rejected_validation');
});

const adminPaths = ['status', 'convergence', 'participants', 'export/responses.csv?cleaned=1',
  'export/responses.csv?cleaned=0', 'export/responses.json?cleaned=1', 'export/participants.csv',
  'export/assignments.csv', 'export/embedding.csv', 'export/imported.csv', 'export/backup.db'];

test('every admin endpoint gives a 401 JSON error without the right token, and logs it without the token', async () => {
  const wrong = 'not-the-token-but-long-enough-xyz';
  for (const p of adminPaths) {
    for (const tok of [null, wrong, TOKEN + 'x', '']) {
      const r = await admin(srv.base, p, tok);
      assert.equal(r.status, 401, p + ' with ' + tok);
      const j = await r.json();
      assert.equal(j.error.code, 'unauthorized', p);
      assert.ok(!JSON.stringify(j).includes(TOKEN));
    }
  }
  await new Promise((res) => setTimeout(res, 50));
  const logs = srv.logs();
  // Bounded logging (server/README.md, Failed admin logins): the first failure from an address is
  // logged, the next ones in access.admin_failure_window_s only counted.
  assert.match(logs, /auth failed: GET \/api\/v1\/admin\/status/);
  assert.equal(logs.split('\n').filter((l) => /auth failed/.test(l)).length, 1);
  assert.ok(!logs.includes(wrong), 'the attempted token is not logged');
  assert.ok(!logs.includes(TOKEN), 'the real token is not logged');
});

test('status: state, batch i of max, responses collected/needed, participants by outcome, ETA', async () => {
  const r = await admin(srv.base, 'status');
  assert.equal(r.status, 200);
  const s = await r.json();
  assert.equal(s.experiment.name, 'admin-test');
  assert.equal(s.experiment.state, 'running');
  assert.equal(s.batch.current, 1);
  assert.equal(s.batch.max_iterations, 3);
  const p = s.participants;
  assert.equal(p.started, 5);
  assert.equal(p.accepted, 2);
  assert.equal(p.rejected_training, 1);
  assert.equal(p.rejected_validation, 1);
  assert.equal(p.in_progress, 1);
  // 2 accepted sessions x 6 test trials, counted at most 2 per triplet.
  assert.ok(s.progress.responses_collected > 0 && s.progress.responses_collected <= 12);
  assert.equal(s.progress.responses_needed, 3 * 10 * 2);
  // The rate is over the time since the first session started (this test
  // is seconds old), but over at least 60 s: 12 responses -> 12 per window.
  const w = s.progress.window_s;
  assert.ok(w >= 60 && w < 3600, 'window ' + w);
  assert.ok(Math.abs(s.progress.responses_per_hour - 12 * 3600 / w) <= 12 * 3600 / w * 0.02);
  const left = s.progress.responses_needed - s.progress.responses_collected;
  const eta = left / s.progress.responses_per_hour * 3600;
  assert.ok(Math.abs(s.progress.eta_s - eta) <= 1, s.progress.eta_s + ' vs ' + eta);
  assert.deepEqual(s.stimuli.map((x) => x.id), STIMULI);
  assert.equal(s.stimuli[0].image, '/stimuli/test/s0.png');
});

test('participants: state, training errors, validation consistency, times, outcome and reason', async () => {
  const j = await (await admin(srv.base, 'participants')).json();
  const by = Object.fromEntries(j.participants.map((p) => [p.worker_id, p]));
  assert.equal(by['W-GOOD-1'].outcome, 'accepted');
  assert.equal(by['W-GOOD-1'].reason, '');
  assert.equal(by['W-GOOD-1'].validation_consistency, 1);
  assert.equal(by['W-TRAIN'].outcome, 'rejected_training');
  assert.match(by['W-TRAIN'].reason, /training errors, more than the 1 allowed/);
  assert.ok(by['W-TRAIN'].training_errors >= 2);
  assert.equal(by['W-INCONS'].outcome, 'rejected_validation');
  assert.match(by['W-INCONS'].reason, /validation consistency 0\.00 below the minimum 0\.50/);
  assert.equal(by['W-RUNNING'].outcome, null);
  assert.equal(by['W-RUNNING'].state, 'experiment');
  for (const p of j.participants) {
    assert.match(p.started_at, ISO_MS);
    assert.equal(typeof p.duration_s, 'number');
    assert.ok(p.duration_s >= 0 && p.duration_s < 600);
  }
});

test('convergence: one entry per batch; metrics not stored yet are null, not invented', async () => {
  const j = await (await admin(srv.base, 'convergence')).json();
  assert.equal(j.series.length, 1);
  const b = j.series[0];
  assert.equal(b.batch, 1);
  assert.equal(b.selector, 'random');
  assert.equal(b.mean_ig, null);
  assert.equal(b.training_error, null);
  assert.equal(b.cv_error, null);
  assert.equal(b.responses_accepted, 12);
  assert.equal(b.responses_accepted_cumulative, 12);
  assert.equal(j.lambda_cv, null);
});

test('responses CSV: contract columns; cleaned = test trials of accepted sessions', async () => {
  const cleanedR = await admin(srv.base, 'export/responses.csv?cleaned=1');
  assert.equal(cleanedR.status, 200);
  assert.match(cleanedR.headers.get('content-type'), /text\/csv/);
  const cleaned = parseCsv(await cleanedR.text());
  assert.deepEqual(cleaned.header.slice(0, CONTRACT.length), CONTRACT);
  assert.equal(cleaned.rows.length, 12);
  for (const r of cleaned.rows) {
    assert.equal(r.kind, 'test');
    assert.equal(r.outcome, 'accepted');
    assert.equal(r.rejected, '0');
    const shown = [r.stimulus_0, r.stimulus_1, r.stimulus_2];
    assert.deepEqual([r.chosen_a, r.chosen_b, r.odd].sort(), [...shown].sort());
    assert.match(r.served_at, ISO_MS);
    assert.match(r.answered_at, ISO_MS);
    assert.equal(r.rt_ms, '1234');
  }
  const raw = parseCsv(await (await admin(srv.base, 'export/responses.csv?cleaned=0')).text());
  const kinds = new Set(raw.rows.map((r) => r.kind));
  assert.deepEqual([...kinds].sort(), ['test', 'training', 'validation']);
  assert.ok(raw.rows.some((r) => r.outcome === 'rejected_validation' && r.rejected === '1'));
});

test('responses JSON: the same rows and columns as the CSV, typed', async () => {
  for (const cleaned of [1, 0]) {
    const csv = parseCsv(await (await admin(srv.base, 'export/responses.csv?cleaned=' + cleaned)).text());
    const r = await admin(srv.base, 'export/responses.json?cleaned=' + cleaned);
    assert.equal(r.status, 200);
    assert.match(r.headers.get('content-type'), /application\/json/);
    assert.match(r.headers.get('content-disposition'), /attachment; filename="triad-admin-test-responses-/);
    const j = await r.json();
    assert.equal(j.cleaned, cleaned === 1);
    assert.deepEqual(j.columns, csv.header);
    assert.equal(j.count, csv.rows.length);
    assert.equal(j.responses.length, csv.rows.length);
    j.responses.forEach((o, i) => {
      for (const c of csv.header) {
        const v = csv.rows[i][c];
        assert.equal(o[c], v === '' ? null : ['session', 'batch', 'trial_index', 'rt_ms', 'rejected', 'repeat_of', 'correct', 'server_rt_ms'].includes(c) ? Number(v) : v, c);
      }
    });
  }
  assert.equal((await admin(srv.base, 'export/responses.json?cleaned=maybe')).status, 400);
});

test('participants CSV: one row per session with the documented columns', async () => {
  const r = await admin(srv.base, 'export/participants.csv');
  assert.equal(r.status, 200);
  const { header, rows } = parseCsv(await r.text());
  assert.deepEqual(header, ['session', 'worker_id', 'assignment_id', 'hit_id', 'state', 'outcome', 'reason',
    'training_errors', 'training_trials', 'validation_consistency', 'answered', 'trials', 'started_at',
    'last_active_at', 'finished_at', 'duration_s', 'completion_code',
    'screening_rule', 'decided_by', 'statistic', 'threshold', 'flagged']);
  assert.equal(rows.length, 5);
  const w = rows.find((x) => x.worker_id === 'W-INCONS');
  assert.equal(w.outcome, 'rejected_validation');
  assert.equal(w.assignment_id, 'ASG-W-INCONS');
  assert.equal(w.validation_consistency, '0');
  assert.match(w.reason, /below the minimum/);
  // What decided, and its threshold (server/README.md "Screening").
  assert.equal(w.screening_rule, 'paper');
  assert.equal(w.decided_by, 'consistency');
  assert.equal(Number(w.statistic), 0);
  assert.equal(Number(w.threshold), 0.5);
});

test('assignments CSV: MTurk batch-review columns, approve/reject per outcome', async () => {
  const r = await admin(srv.base, 'export/assignments.csv');
  assert.equal(r.status, 200);
  const text = await r.text();
  const { header, rows } = parseCsv(text);
  assert.deepEqual(header, ['HITId', 'AssignmentId', 'WorkerId', 'Approve', 'Reject']);
  const by = Object.fromEntries(rows.map((x) => [x.WorkerId, x]));
  assert.equal(rows.length, 4, 'the unfinished session has nothing to review');
  assert.equal(by['W-GOOD-1'].Approve, 'x');
  assert.equal(by['W-GOOD-1'].Reject, '');
  assert.equal(by['W-GOOD-1'].AssignmentId, 'ASG-W-GOOD-1');
  assert.equal(by['W-GOOD-1'].HITId, 'HIT-1');
  assert.equal(by['W-TRAIN'].Approve, 'x', 'training failures are paid by default');
  assert.equal(by['W-INCONS'].Approve, '');
  assert.match(by['W-INCONS'].Reject, /agreed 0% of the time; this HIT required at least 50%/);
  const both = parseCsv(await (await admin(srv.base, 'export/assignments.csv?reject=validation,training')).text());
  assert.match(both.rows.find((x) => x.WorkerId === 'W-TRAIN').Reject, /practice comparisons/);
  const none = parseCsv(await (await admin(srv.base, 'export/assignments.csv?reject=none')).text());
  assert.ok(none.rows.every((x) => x.Approve === 'x'));
  assert.equal((await admin(srv.base, 'export/assignments.csv?reject=everyone')).status, 400);
});

test('embedding CSV: 404 JSON error until an embedding has been fitted', async () => {
  const r = await admin(srv.base, 'export/embedding.csv');
  assert.equal(r.status, 404);
  const j = await r.json();
  assert.equal(j.error.code, 'not_found');
  assert.equal((await admin(srv.base, 'export/embedding.csv?which=other')).status, 400);
});

test('triad import: classic and Salmon CSVs into the running experiment, exported as classic triplets', async () => {
  const bin = process.env.TRIAD_BIN;
  const classic = path.join(exp.dir, 'classic.csv');
  fs.writeFileSync(classic, 'head,near,far,worker_id\ns0,s1,s2,L1\n3,4,5,L2\n');
  const salmon = path.join(exp.dir, 'responses.csv');
  fs.writeFileSync(salmon, 'head,left,right,winner,loser,puid,response_time\n0,2,5,5,2,p-1,1.2\n1.0,3.0,4.0,3.0,4.0,p-2,2.5\n');
  let out = execFileSync(bin, ['import', exp.cfgPath, classic], { encoding: 'utf8' });
  assert.match(out, /imported 2 of 2 triplets/);
  out = execFileSync(bin, ['import', exp.cfgPath, salmon, '--format', 'salmon', '--source', 'salmon-run-1'], { encoding: 'utf8' });
  assert.match(out, /imported 2 of 2 triplets/);
  // The same file again adds nothing.
  out = execFileSync(bin, ['import', exp.cfgPath, classic], { encoding: 'utf8' });
  assert.match(out, /imported 0 of 2 triplets/);
  // A bad file names its line, exits 1, and adds nothing.
  const bad = path.join(exp.dir, 'bad.csv');
  fs.writeFileSync(bad, 'head,near,far\ns0,s1,s2\ns0,gold,s2\n');
  assert.throws(() => execFileSync(bin, ['import', exp.cfgPath, bad], { stdio: 'pipe' }),
    (e) => e.status === 1 && /bad\.csv: line 3, column 'near': 'gold'/.test(String(e.stderr)));

  const r = await admin(srv.base, 'export/imported.csv');
  assert.equal(r.status, 200);
  const { header, rows } = parseCsv(await r.text());
  assert.deepEqual(header, ['head', 'near', 'far', 'worker_id', 'source', 'line']);
  assert.deepEqual(rows.map((x) => [x.head, x.near, x.far, x.worker_id, x.source, x.line]), [
    ['s0', 's1', 's2', 'L1', 'classic.csv', '2'],
    ['s3', 's4', 's5', 'L2', 'classic.csv', '3'],
    ['s0', 's5', 's2', 'p-1', 'salmon-run-1', '2'],
    ['s1', 's3', 's4', 'p-2', 'salmon-run-1', '3'],
  ]);
  const st = await (await admin(srv.base, 'status')).json();
  assert.equal(st.imported_triplets, 4);
});

test('backup: an online snapshot download that triad restore accepts', async () => {
  const r = await admin(srv.base, 'export/backup.db');
  assert.equal(r.status, 200);
  assert.equal(r.headers.get('content-type'), 'application/vnd.sqlite3');
  assert.match(r.headers.get('content-disposition'), /filename="triad-admin-test-.*\.db"/);
  const bytes = Buffer.from(await r.arrayBuffer());
  assert.equal(bytes.subarray(0, 16).toString('latin1'), 'SQLite format 3\0');
  const bk = path.join(exp.dir, 'backup.db');
  fs.writeFileSync(bk, bytes);
  const bin = process.env.TRIAD_BIN;
  // The running server holds its database: restore refuses to overwrite it.
  assert.throws(() => execFileSync(bin, ['restore', bk, exp.cfg.database, '--force'], { stdio: 'pipe' }),
    (e) => /in use/.test(String(e.stderr)));
  const copy = path.join(exp.dir, 'restored.db');
  const out = execFileSync(bin, ['restore', bk, copy], { encoding: 'utf8' });
  assert.match(out, /schema version \d+/);
  // The restored copy serves the same data.
  const cfg2 = { ...exp.cfg, database: copy };
  const cfg2Path = path.join(exp.dir, 'config2.json');
  fs.writeFileSync(cfg2Path, JSON.stringify(cfg2));
  const srv2 = await startServer(cfg2Path);
  try {
    const a = await (await admin(srv.base, 'export/responses.csv?cleaned=0')).text();
    const b = await (await admin(srv2.base, 'export/responses.csv?cleaned=0')).text();
    assert.equal(b, a);
  } finally {
    await srv2.stop();
  }
});
