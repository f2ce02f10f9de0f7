// protocol.test.mjs: whole participant sessions over HTTP (paper §4;
// server/README.md, Participant protocol): acceptance, training failure,
// validation failure and the cleaned export, early answers, repeat workers,
// reloads, duplicated and out-of-turn answers.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import {
  makeExperiment, startServer, api, admin, playSession, startSession, sleep,
  shownIds, trainingPair, consistentPair, parseCsv,
} from './helpers.mjs';

let exp, srv, base;
before(async () => {
  // The paper's screening rule: these sessions of 4 test trials and one
  // repeat are too short for the fair rule to reject anyone (its own tests:
  // validation.test.mjs, image_bot.test.mjs).
  exp = makeExperiment({ n: 7, protocol: { screening: 'paper' }, sampling: { batch_size: 20, responses_per_triplet: 3 } });
  srv = await startServer(exp.config);
  base = srv.url;
});
after(async () => { await srv.stop(); exp.cleanup(); });

test('a diligent participant is accepted; the cleaned export has their test trials', async () => {
  const r = await playSession(base, 'GOODWORKER1');
  assert.equal(r.outcome, 'accepted');
  assert.match(r.done.completion_code, /^[0-9A-F]{10}$/);
  const phases = r.trials.map((t) => t.phase);
  assert.deepEqual(phases, ['training', 'training', 'experiment', 'experiment', 'experiment', 'experiment', 'experiment']);
  assert.deepEqual(r.trials.map((t) => t.index), [0, 1, 0, 1, 2, 3, 4]);
  assert.ok(r.trials.every((t) => t.images.length === 3 && t.enable_after_ms === 20));
  // 4 test trials, never the same triplet twice; the validation trial repeats one.
  const exp5 = r.trials.filter((t) => t.phase === 'experiment').map((t) => shownIds(t).slice().sort().join(' '));
  assert.equal(new Set(exp5).size, 4);
  const csv = await admin(base, '/api/v1/admin/export/responses.csv?cleaned=1');
  assert.equal(csv.status, 200);
  assert.match(csv.headers.get('content-type'), /^text\/csv/);
  assert.ok(csv.text.startsWith('session,worker_id,assignment_id,hit_id,batch,trial_index,kind,stimulus_0,stimulus_1,stimulus_2,chosen_a,chosen_b,odd,rt_ms,served_at,answered_at,outcome,rejected'));
  const rows = parseCsv(csv.text).filter((x) => x.worker_id === 'GOODWORKER1');
  assert.equal(rows.length, 4);
  for (const row of rows) {
    assert.equal(row.kind, 'test');
    assert.equal(row.outcome, 'accepted');
    assert.equal(row.rejected, '0');
    assert.equal(row.batch, '1');
    const shown = [row.stimulus_0, row.stimulus_1, row.stimulus_2];
    assert.deepEqual([row.chosen_a, row.chosen_b, row.odd].sort(), shown.slice().sort());
    // The consistent participant picks the two smallest ids.
    const sorted = shown.slice().sort((a, b) => Number(a.slice(1)) - Number(b.slice(1)));
    assert.deepEqual([row.chosen_a, row.chosen_b].sort(), sorted.slice(0, 2).sort());
    assert.match(row.served_at, /^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$/);
    assert.ok(Date.parse(row.answered_at) - Date.parse(row.served_at) >= 20);
    assert.equal(row.rt_ms, '35');
  }
  // The raw export also has the training and validation rows.
  const raw = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv')).text).filter((x) => x.worker_id === 'GOODWORKER1');
  assert.deepEqual(raw.map((x) => x.kind).sort(), ['test', 'test', 'test', 'test', 'training', 'training', 'validation']);
  const val = raw.find((x) => x.kind === 'validation');
  const orig = raw.find((x) => x.trial_index === val.repeat_of);
  assert.equal(orig.kind, 'test');
  assert.ok(Number(val.trial_index) > Number(orig.trial_index), 'validation comes after its original');
  const vs = [val.stimulus_0, val.stimulus_1, val.stimulus_2], os = [orig.stimulus_0, orig.stimulus_1, orig.stimulus_2];
  assert.deepEqual(vs.slice().sort(), os.slice().sort());
  for (let p = 0; p < 3; p++) assert.notEqual(vs[p], os[p], 'every image moves in the repeat');
});

test('a training failure ends the session and it never gets an experiment trial', async () => {
  const r = await playSession(base, 'BADTRAINER1', { trainingWrong: true });
  assert.equal(r.outcome, 'rejected_training');
  assert.equal(r.trials.length, 1); // training_max_errors 0: the first wrong answer ends it
  assert.ok(r.trials.every((t) => t.phase === 'training'));
  const again = await api(base, 'GET', `/api/v1/sessions/${r.session}/trial`);
  assert.equal(again.json.state, 'done');
  assert.equal(again.json.outcome, 'rejected_training');
  const ps = (await admin(base, '/api/v1/admin/participants')).json.participants;
  const me = ps.find((p) => p.worker_id === 'BADTRAINER1');
  assert.equal(me.outcome, 'rejected_training');
  assert.equal(me.training_errors, 1);
});

test('a validation failure rejects the session, flags its rows, and the cleaned export leaves it out', async () => {
  // Always clicking positions 0 and 1 is inconsistent: the repeat moves every image.
  const r = await playSession(base, 'CLICKER1', { choose: () => [0, 1] });
  assert.equal(r.outcome, 'rejected_validation');
  const cleaned = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv?cleaned=1')).text);
  assert.equal(cleaned.filter((x) => x.worker_id === 'CLICKER1').length, 0);
  const raw = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv?cleaned=0')).text).filter((x) => x.worker_id === 'CLICKER1');
  const tests = raw.filter((x) => x.kind === 'test');
  assert.equal(tests.length, 4, 'flagged rows are kept');
  assert.ok(tests.every((x) => x.rejected === '1' && x.outcome === 'rejected_validation'));
  const me = (await admin(base, '/api/v1/admin/participants')).json.participants.find((p) => p.worker_id === 'CLICKER1');
  assert.equal(me.validation_consistency, 0);
});

test('an early answer is refused with too_early and nothing is stored', async () => {
  const slow = makeExperiment({ protocol: { delay_ms: 60000 } });
  const s2 = await startServer(slow.config);
  try {
    const session = await startSession(s2.url, 'HASTY1');
    const t = (await api(s2.url, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
    const a = await api(s2.url, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: trainingPair(t), rt_ms: 5 });
    assert.equal(a.status, 425);
    assert.equal(a.json.error.code, 'too_early');
    const raw = await admin(s2.url, '/api/v1/admin/export/responses.csv');
    assert.equal(parseCsv(raw.text).length, 0, 'no answer row');
    const again = (await api(s2.url, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
    assert.equal(again.id, t.id, 'still the same trial');
    const me = (await admin(s2.url, '/api/v1/admin/participants')).json.participants[0];
    assert.equal(me.answered, 0);
  } finally {
    await s2.stop();
    slow.cleanup();
  }
});

test('a repeat worker is refused; an MTurk preview starts no session', async () => {
  const first = await startSession(base, 'REPEAT1', { assignment_id: 'ASSIGN1', hit_id: 'HIT1', turk_submit_to: 'https://workersandbox.mturk.com/' });
  // The same assignment again (lost reply, another browser) resumes the session.
  const again = await api(base, 'POST', '/api/v1/sessions', { worker_id: 'REPEAT1', assignment_id: 'ASSIGN1' });
  assert.equal(again.status, 200);
  assert.equal(again.json.resumed, true);
  assert.equal(again.json.session, first);
  const r = await api(base, 'POST', '/api/v1/sessions', { worker_id: 'REPEAT1', assignment_id: 'ASSIGN2' });
  assert.equal(r.status, 409);
  assert.equal(r.json.error.code, 'repeat_worker');
  const p = await api(base, 'POST', '/api/v1/sessions', { worker_id: 'PREVIEWER', assignment_id: 'ASSIGNMENT_ID_NOT_AVAILABLE' });
  assert.equal(p.status, 400);
  assert.equal(p.json.error.code, 'preview');
  const ps = (await admin(base, '/api/v1/admin/participants')).json.participants;
  assert.equal(ps.filter((x) => x.worker_id === 'REPEAT1').length, 1);
  assert.equal(ps.filter((x) => x.worker_id === 'PREVIEWER').length, 0);
});

test('a reload resumes the same trial with its original served time', async () => {
  const session = await startSession(base, 'RELOADER1');
  const first = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json;
  await sleep(30);
  const second = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json;
  assert.deepEqual(second, first);
  // Also in the experiment phase, where a reload must not assign a new triplet.
  for (let i = 0; i < 2; i++) {
    const t = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
    await sleep(35);
    assert.equal((await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: trainingPair(t), rt_ms: 35 })).status, 200);
  }
  const e1 = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json;
  assert.equal(e1.trial.phase, 'experiment');
  await sleep(30);
  const e2 = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json;
  assert.deepEqual(e2, e1);
  // The served time is kept, so an answer right after the reload is on time.
  const a = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: e2.trial.id, pair: consistentPair(e2.trial), rt_ms: 1 });
  assert.equal(a.status, 200);
});

test('a duplicated answer is idempotent; other answers out of turn are refused', async () => {
  const session = await startSession(base, 'DUPLICATOR1');
  const t = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
  await sleep(35);
  const body = { trial_id: t.id, pair: trainingPair(t), rt_ms: 35 };
  const a1 = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, body);
  const a2 = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, body);
  assert.equal(a1.status, 200);
  assert.equal(a1.json.correct, true);
  assert.deepEqual(a1.json.correct_pair, trainingPair(t));
  assert.equal(a2.status, 200);
  assert.deepEqual(a2.json, a1.json, 'same reply');
  // The pair in the other order is the same answer.
  const a3 = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { ...body, pair: [body.pair[1], body.pair[0]] });
  assert.deepEqual(a3.json, a1.json);
  // A different answer to the answered trial is a conflict.
  const other = [0, 1, 2].filter((p) => p !== body.pair[0]).slice(0, 2);
  const a4 = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { ...body, pair: other });
  assert.equal(a4.status, 409);
  assert.equal(a4.json.error.code, 'already_answered');
  const raw = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv')).text).filter((x) => x.worker_id === 'DUPLICATOR1');
  assert.equal(raw.length, 1, 'one row');
  // An answer to a trial that is not current (not yet served) is refused.
  const cur = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
  assert.notEqual(cur.id, t.id);
  const unknown = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: 'ffffffffffffffff', pair: [0, 1], rt_ms: 1 });
  assert.equal(unknown.status, 404);
  assert.equal(unknown.json.error.code, 'unknown_trial');
  // Another session's trial id is not this session's.
  const otherSession = await startSession(base, 'DUPLICATOR2');
  const ot = (await api(base, 'GET', `/api/v1/sessions/${otherSession}/trial`)).json.trial;
  const cross = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: ot.id, pair: [0, 1], rt_ms: 1 });
  assert.equal(cross.status, 404);
});

test('a finished session refuses new answers to its trials', async () => {
  // (Not-yet-served trials are never visible in the API; the store unit test
  // checks that answering one is refused with not_current_trial.)
  const r = await playSession(base, 'FINISHER1');
  assert.equal(r.outcome, 'accepted');
  const last = r.trials[r.trials.length - 1];
  const first = r.trials[0];
  const again = await api(base, 'POST', `/api/v1/sessions/${r.session}/answer`, { trial_id: first.id, pair: [0, 1, 2].filter((p) => !trainingPair(first).includes(p)).concat(trainingPair(first)[0]).sort(), rt_ms: 1 });
  assert.equal(again.status, 409);
  assert.ok(last.id);
});

test('a session that sees every triplet of a one-batch study still gets its repeats', async () => {
  // test_trials equal to batch_size = C(6,3): after its last test trial a
  // session has no unseen triplet left, and each of its validation trials
  // must still be served (it was a 500 when one came after the last test
  // trial).  Eight sessions: in most of them a repeat comes last.
  const small = makeExperiment({ n: 6, protocol: { test_trials: 20, validation_trials: 4, screening: 'paper' },
    sampling: { batch_size: 20, responses_per_triplet: 8, max_iterations: 1 } });
  const s = await startServer(small.config);
  try {
    for (let w = 0; w < 8; w++) {
      const r = await playSession(s.url, `ALLSEEN${w}`);
      assert.equal(r.outcome, 'accepted');
      const exp = r.trials.filter((t) => t.phase === 'experiment');
      assert.equal(exp.length, 24);
      assert.equal(new Set(exp.map((t) => shownIds(t).slice().sort().join(' '))).size, 20);
    }
  } finally {
    await s.stop();
    small.cleanup();
  }
});
