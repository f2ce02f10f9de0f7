// evidence.test.mjs: what `triad reconcile` may conclude from a platform's
// records (server/README.md, Reconciliation with the platform's records), and
// participant ids in the form their platform defines (server/README.md,
// Participant ids), against a real server.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { makeExperiment, startServer, api, admin, playSession, parseCsv, BIN } from './helpers.mjs';

async function withServer(opts, fn) {
  const exp = makeExperiment(opts);
  const srv = await startServer(exp.config);
  try {
    return await fn(srv.url, exp);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
}

function reconcile(config, file) {
  return new Promise((resolve) => {
    execFile(BIN, ['reconcile', config, file], (err, stdout, stderr) =>
      resolve({ code: err ? err.code : 0, json: err ? null : JSON.parse(stdout), stderr }));
  });
}

const confirmedWorkers = async (base) =>
  [...new Set(parseCsv((await admin(base, '/api/v1/admin/export/responses.csv?confirmed=1')).text).map((x) => x.worker_id))].sort();

test('reconcile: a re-import never erases a code, and only a finished session with the same code confirms', async () => {
  await withServer({}, async (base, exp) => {
    const codes = {};
    for (const w of ['W1', 'W2', 'W4', 'W5']) {
      const r = await playSession(base, w);
      assert.equal(r.outcome, 'accepted');
      codes[w] = r.done.completion_code;
    }
    // W3 never finishes: it was never shown a code.
    await playSession(base, 'W3', { stopAfter: 1 });
    const first = join(exp.dir, 'Batch_1_batch_results.csv');
    writeFileSync(first, [
      '"HITId","AssignmentId","WorkerId","AssignmentStatus","Answer.completion_code"',
      `"H","","W1","Submitted","${codes.W1}"`,
      '"H","","W2","Submitted","FORGED"',
      '"H","","W3","Submitted",""',
      `"H","","W4","Submitted","${codes.W4.toLowerCase()}"`,
    ].join('\r\n') + '\r\n');
    const a = await reconcile(exp.config, first);
    assert.equal(a.code, 0, a.stderr);
    assert.deepEqual(a.json.reasons, {
      'submitted on the platform': 2, 'completion code differs': 1, 'session not finished': 1,
      'no platform record': 1,
    });
    assert.deepEqual(await confirmedWorkers(base), ['W1', 'W4']);
    // The same batch downloaded from a template whose field is another name:
    // statuses update, the codes imported before stay.
    const again = join(exp.dir, 'Batch_1_batch_results_again.csv');
    writeFileSync(again, [
      '"HITId","AssignmentId","WorkerId","AssignmentStatus","Answer.surveycode"',
      ...['W1', 'W2', 'W3', 'W4', 'W5'].map((w) => `"H","","${w}","Approved","${codes[w] || ''}"`),
    ].join('\r\n') + '\r\n');
    const b = await reconcile(exp.config, again);
    assert.equal(b.code, 0, b.stderr);
    assert.deepEqual(b.json.reasons, {
      'submitted on the platform': 2, 'completion code differs': 1, 'session not finished': 1,
      'platform record shows no completion code': 1,
    });
    assert.deepEqual(await confirmedWorkers(base), ['W1', 'W4']);
  });
});

test('participant ids: MTurk ids are upper-case, Prolific ids lower-case, wherever they are spelt otherwise', async () => {
  await withServer({}, async (base, exp) => {
    const start = (body) => api(base, 'POST', '/api/v1/sessions', body);
    const m1 = await start({ worker_id: 'A2B3C4D5E6', assignment_id: '3ABCASG', hit_id: '3HIT', platform: 'mturk' });
    assert.equal(m1.status, 201);
    const m2 = await start({ worker_id: 'a2b3c4d5e6', assignment_id: '3abcasg', hit_id: '3hit', platform: 'mturk' });
    assert.equal(m2.status, 200, m2.text); // the same person, resumed
    assert.equal(m2.json.session, m1.json.session);
    const m3 = await start({ worker_id: 'a2b3c4d5e6', assignment_id: '3OTHER', platform: 'mturk' });
    assert.equal(m3.status, 409, m3.text); // a repeat worker, not a new one
    const pid = '5f3a9c0e1b2d4e6f7a8b9c0d';
    const p1 = await start({ worker_id: pid.toUpperCase(), assignment_id: 'AB'.repeat(12), platform: 'prolific' });
    assert.equal(p1.status, 201);
    const p2 = await start({ worker_id: pid, assignment_id: 'ab'.repeat(12), platform: 'prolific' });
    assert.equal(p2.status, 200, p2.text);
    assert.equal(p2.json.session, p1.json.session);
    const csv = parseCsv((await admin(base, '/api/v1/admin/export/participants.csv')).text);
    assert.deepEqual(csv.map((x) => x.worker_id).sort(), [pid, 'A2B3C4D5E6']);
    // Ids without a platform are the researcher's own: kept as given.
    assert.equal((await start({ worker_id: 'lab-Anna' })).status, 201);
    assert.equal((await start({ worker_id: 'lab-anna' })).status, 201);
    // reconcile reads the platform's file the same way.
    const file = join(exp.dir, 'results.csv');
    writeFileSync(file, '"AssignmentId","WorkerId","AssignmentStatus","Answer.completion_code"\n"3abcasg","a2b3c4d5e6","Submitted","X"\n');
    const r = await reconcile(exp.config, file);
    assert.equal(r.code, 0, r.stderr);
    assert.equal(r.json.records_without_session, 0);
    assert.equal(r.json.reasons['session not finished'], 1);
  });
});
