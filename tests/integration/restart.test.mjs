// restart.test.mjs: state survives restarts (issue 2 §6, §7): a clean
// SIGTERM restart in the middle of a session and of a batch, and kill -9
// right after an acknowledged answer.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { makeExperiment, startServer, api, admin, playSession, startSession, sleep, trainingPair, consistentPair, parseCsv } from './helpers.mjs';

test('a restart keeps sessions, trials, answers and batches', async () => {
  const exp = makeExperiment({ n: 6, sampling: { batch_size: 4, responses_per_triplet: 1, max_iterations: 3 } });
  let srv = await startServer(exp.config);
  try {
    assert.equal((await playSession(srv.url, 'BEFORE1')).outcome, 'accepted');
    // Wait for batch 2, then stop in the middle of a second session.
    for (let i = 0; i < 200 && (await admin(srv.url, '/api/v1/admin/status')).json.batches.length < 2; i++) await sleep(25);
    const partial = await playSession(srv.url, 'MIDWAY1', { stopAfter: 3 });
    const current = (await api(srv.url, 'GET', `/api/v1/sessions/${partial.session}/trial`)).json;
    const before = (await admin(srv.url, '/api/v1/admin/status')).json;
    const csvBefore = (await admin(srv.url, '/api/v1/admin/export/responses.csv')).text;
    const { code, signal } = await srv.stop('SIGTERM');
    assert.equal(code, 0, `clean exit (signal ${signal})`);

    srv = await startServer(exp.config);
    const after = (await admin(srv.url, '/api/v1/admin/status')).json;
    assert.deepEqual(after.batches, before.batches);
    assert.deepEqual(after.participants, before.participants);
    assert.equal((await admin(srv.url, '/api/v1/admin/export/responses.csv')).text, csvBefore);
    // The session resumes at the same trial, with the same served time.
    const resumed = (await api(srv.url, 'GET', `/api/v1/sessions/${partial.session}/trial`)).json;
    assert.deepEqual(resumed, current);
    // The repeat worker rule also survives.
    assert.equal((await api(srv.url, 'POST', '/api/v1/sessions', { worker_id: 'BEFORE1' })).status, 409);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('kill -9 loses no acknowledged answer', async () => {
  const exp = makeExperiment({ n: 6 });
  let srv = await startServer(exp.config);
  try {
    const session = await startSession(srv.url, 'CRASHER1');
    const acked = [];
    for (let i = 0; i < 4; i++) {
      const t = (await api(srv.url, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
      await sleep(35);
      const pair = t.phase === 'training' ? trainingPair(t) : consistentPair(t);
      const a = await api(srv.url, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair, rt_ms: 35 });
      assert.equal(a.status, 200);
      acked.push(t.id);
    }
    await srv.stop('SIGKILL'); // right after the last acknowledgement
    srv = await startServer(exp.config);
    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv')).text);
    assert.deepEqual(rows.map((r) => r.trial_id), acked);
    const me = (await admin(srv.url, '/api/v1/admin/participants')).json.participants[0];
    assert.equal(me.answered, 4);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
