// batches.test.mjs: the batch lifecycle over HTTP (paper §4; server/README.md,
// Batches): a batch completes and the next one starts, the experiment finishes
// after max_iterations, concurrent sessions, abandoned assignments released, and
// a served-out batch opens the next while its sessions still answer, with what an
// abandoned session leaves missing served again first.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import {
  makeExperiment, startServer, api, admin, playSession, startSession, sleep, shownIds, parseCsv,
} from './helpers.mjs';

async function waitFor(fn, what, ms = 10000) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) throw new Error('timed out waiting for ' + what);
    await sleep(25);
  }
}

test('a batch completes, the next one starts, and after max_iterations new sessions are told there is no work', async () => {
  // 6 stimuli = 20 triplets; batches of 4, one accepted response each: one
  // accepted session of 4 test trials completes a batch.
  const exp = makeExperiment({ n: 6, protocol: { test_trials: 4, validation_trials: 1 }, sampling: { batch_size: 4, responses_per_triplet: 1, max_iterations: 2 } });
  const srv = await startServer(exp.config);
  try {
    const s0 = (await admin(srv.url, '/api/v1/admin/status')).json;
    assert.equal(s0.batch.current, 1);
    assert.equal(s0.batch.state, 'active');
    assert.equal(s0.batch.responses_needed, 4);
    assert.equal(s0.batches[0].selector, 'random');
    const r1 = await playSession(srv.url, 'W1');
    assert.equal(r1.outcome, 'accepted');
    const s1 = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.batches.length === 2 ? s : null;
    }, 'batch 2');
    assert.equal(s1.batches[0].state, 'complete');
    assert.ok(s1.batches[0].completed_at);
    assert.equal(s1.batches[0].responses_accepted, 4);
    assert.equal(s1.batch.current, 2);
    assert.equal(s1.batch.state, 'active');
    assert.equal(s1.experiment.state, 'running');
    // Batch 2 holds triplets nobody was asked: the second participant's test
    // trials are all new ones, exported with batch 2.
    const r2 = await playSession(srv.url, 'W2');
    assert.equal(r2.outcome, 'accepted');
    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv?cleaned=1')).text);
    const key = (x) => [x.stimulus_0, x.stimulus_1, x.stimulus_2].sort().join(' ');
    const b1 = rows.filter((x) => x.batch === '1').map(key), b2 = rows.filter((x) => x.batch === '2').map(key);
    assert.equal(b1.length, 4);
    assert.equal(b2.length, 4);
    assert.equal(new Set([...b1, ...b2]).size, 8, 'batch 2 is unseen triplets');
    const s2 = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.experiment.state === 'converged' ? s : null;
    }, 'converged');
    assert.equal(s2.batches.length, 2);
    assert.ok(s2.batches.every((b) => b.state === 'complete'));
    const late = await api(srv.url, 'POST', '/api/v1/sessions', { worker_id: 'LATECOMER' });
    assert.equal(late.status, 410);
    assert.equal(late.json.error.code, 'experiment_finished');
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('concurrent sessions share the batch, fewest responses first, never a triplet twice', async () => {
  // 8 triplets, 4 test trials each: the first two sessions to reach the
  // experiment split the batch between them.
  const exp = makeExperiment({ n: 7, protocol: { test_trials: 4, validation_trials: 0 }, sampling: { batch_size: 8, responses_per_triplet: 1, max_iterations: 5 } });
  const srv = await startServer(exp.config);
  try {
    const results = await Promise.all(['C1', 'C2', 'C3', 'C4'].map((w) => playSession(srv.url, w)));
    for (const r of results) {
      assert.equal(r.outcome, 'accepted');
      const keys = r.trials.filter((t) => t.phase === 'experiment').map((t) => shownIds(t).sort().join(' '));
      assert.equal(new Set(keys).size, keys.length, 'no triplet twice to one participant');
    }
    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv?cleaned=1')).text);
    assert.equal(rows.length, 16);
    const status = (await admin(srv.url, '/api/v1/admin/status')).json;
    assert.equal(status.participants.accepted, 4);
    // Batch 1 got every one of its 8 triplets answered at least once: with
    // fewest-first, the batch completes after the first two sessions' worth.
    const b1 = status.batches[0];
    assert.equal(b1.state, 'complete');
    assert.equal(b1.responses_accepted + (status.batches[1] ? status.batches[1].responses_accepted : 0), 16);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('an abandoned assignment gives its triplets back after assignment_timeout_s', async () => {
  const exp = makeExperiment({ n: 6, protocol: { training_trials: 0, test_trials: 4, validation_trials: 0, assignment_timeout_s: 1 }, sampling: { batch_size: 4 } });
  const srv = await startServer(exp.config);
  try {
    const session = await startSession(srv.url, 'QUITTER');
    const t = (await api(srv.url, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
    assert.equal(t.phase, 'experiment');
    let s = (await admin(srv.url, '/api/v1/admin/status')).json;
    assert.equal(s.batch.responses_pending, 1, 'the served triplet is pending');
    await sleep(1300); // > assignment_timeout_s without activity
    s = await waitFor(async () => {
      const x = (await admin(srv.url, '/api/v1/admin/status')).json;
      return x.batch.responses_pending === 0 ? x : null;
    }, 'release');
    assert.equal(s.participants.abandoned, 1);
    const me = await api(srv.url, 'GET', `/api/v1/sessions/${session}/trial`);
    assert.equal(me.json.state, 'done');
    assert.equal(me.json.outcome, 'abandoned');
    const late = await api(srv.url, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: [0, 1], rt_ms: 1 });
    assert.equal(late.status, 409);
    assert.equal(late.json.error.code, 'session_done');
    // A new participant can take the released triplet (the batch has only 4).
    const r = await playSession(srv.url, 'TAKER');
    assert.equal(r.outcome, 'accepted');
    const keys = r.trials.map((x) => shownIds(x).sort().join(' '));
    assert.ok(keys.includes(shownIds(t).sort().join(' ')));
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('a served-out batch opens the next one while its last session answers; what it leaves missing is served again first', async () => {
  // 7 stimuli, batches of 4 triplets answered once, sessions of 2 test trials.
  const exp = makeExperiment({ n: 7, protocol: { training_trials: 0, test_trials: 2, validation_trials: 0, assignment_timeout_s: 1 }, sampling: { batch_size: 4, responses_per_triplet: 1, max_iterations: 4 } });
  const srv = await startServer(exp.config);
  try {
    const a = await playSession(srv.url, 'FIRST');
    assert.equal(a.outcome, 'accepted');
    // B answers one trial and is served its second: batch 1 is served out with
    // half its answers accepted, and batch 2 opens while B is still answering.
    const b = await playSession(srv.url, 'SLOW', { stopAfter: 1 });
    assert.equal(b.outcome, null);
    const s1 = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.batches.length === 2 ? s : null;
    }, 'batch 2 while batch 1 is still being answered');
    assert.equal(s1.batches[0].state, 'complete');
    assert.equal(s1.batches[0].responses_accepted, 2);
    assert.equal(s1.batches[0].responses_pending, 2);
    // B walks away: its 2 answers are released, and the next session gets
    // B's triplets of batch 1 before any of batch 2's.
    const served = await api(srv.url, 'GET', `/api/v1/sessions/${b.session}/trial`);
    const bKeys = b.trials.map((t) => shownIds(t).sort().join(' ')).concat(shownIds(served.json.trial).sort().join(' '));
    await sleep(1300); // > assignment_timeout_s
    await waitFor(async () => {
      const x = (await admin(srv.url, '/api/v1/admin/status')).json;
      return x.participants.abandoned === 1 && x.batches[0].responses_pending === 0 ? x : null;
    }, 'release');
    const c = await playSession(srv.url, 'TAKER');
    assert.equal(c.outcome, 'accepted');
    assert.deepEqual(c.trials.map((t) => shownIds(t).sort().join(' ')).sort(), [...bKeys].sort());
    const s2 = (await admin(srv.url, '/api/v1/admin/status')).json;
    assert.equal(s2.batches[0].responses_accepted, 4);
    assert.equal(s2.batches[1].responses_accepted, 0);
    // Batch 2 waited untouched: the next session answers it.
    const d = await playSession(srv.url, 'NEXT');
    assert.equal(d.outcome, 'accepted');
    const s3 = (await admin(srv.url, '/api/v1/admin/status')).json;
    assert.equal(s3.batches[1].responses_accepted, 2);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
