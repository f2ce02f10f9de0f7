// restart.test.mjs: state survives restarts (server/README.md, Storage and
// durability): a clean SIGTERM restart in the middle of a session and of a
// batch, and kill -9 right after an acknowledged answer.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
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

// Participants answer flat out while the server is killed with -9 `kills`
// times; returns the acknowledged answers (`${session}/${trial_id}`), the
// refused requests and the last server, still running.  With until, the
// participants go on after the kills until until(url) is true (at most 60 s).
// pace: ms a participant waits before answering (the early-start test slows
// its crowd so that the scheduler's 100 ms check sees a batch part done).
async function answerUnderKills(exp, kills, until = null, pace = 8) {
  let srv = await startServer(exp.config);
  let up = Promise.resolve(srv);
  const acked = [];
  let stop = false, errors = 0;
  // One request, retried across kills until the server (whichever) answers.
  async function call(method, path, body) {
    for (let attempt = 0; attempt < 400; attempt++) {
      const s = await up;
      try {
        return await api(s.url, method, path, body);
      } catch {
        await sleep(10); // the server is down: wait for the next one
      }
    }
    throw new Error(`${method} ${path}: no server for 4 s`);
  }
  async function participant(k) {
    let gen = 0;
    while (!stop) {
      const worker = `K${k}G${gen++}`;
      const st = await call('POST', '/api/v1/sessions', { worker_id: worker, assignment_id: `A${worker}` });
      if (st.status === 410) return; // the experiment is finished
      if (st.status !== 201 && st.status !== 200) { errors++; return; }
      const session = st.json.session;
      for (let step = 0; step < 100 && !stop; step++) {
        const t = await call('GET', `/api/v1/sessions/${session}/trial`);
        if (t.status !== 200) { errors++; return; }
        if (t.json.state === 'done') break;
        const trial = t.json.trial;
        await sleep(pace);
        const pair = trial.phase === 'training' ? trainingPair(trial) : consistentPair(trial);
        const a = await call('POST', `/api/v1/sessions/${session}/answer`, { trial_id: trial.id, pair, rt_ms: 8 });
        if (a.status !== 200) { errors++; return; }
        acked.push(`${session}/${trial.id}`);
      }
    }
  }
  const players = Array.from({ length: 24 }, (_, k) => participant(k));
  const keepAlive = setInterval(() => {}, 1000); // the test waits on sockets only at times
  try {
    for (let kill = 0; kill < kills; kill++) {
      // Kill while answers are flowing: after a few new acknowledgements
      // (bounded in time, so a slow machine only makes the test slower).
      const before = acked.length;
      for (let i = 0; i < 150 && acked.length < before + 4 + (kill % 5) * 3; i++) await sleep(20);
      let release, fail;
      up = new Promise((res, rej) => { release = res; fail = rej; });
      up.catch(() => {});
      await srv.stop('SIGKILL');
      try {
        srv = await startServer(exp.config);
      } catch (e) {
        fail(e);
        throw e;
      }
      release(srv);
    }
    await sleep(200);
    for (let i = 0; until && i < 600 && !(await until(srv.url)); i++) await sleep(100);
  } finally {
    stop = true;
    await Promise.all(players);
    clearInterval(keepAlive);
  }
  return { srv, acked, errors };
}

// Every acknowledged answer is in the database, and the batch counters agree
// with the trials (n_pending = served test trials of unfinished sessions,
// n_accepted = test trials of accepted sessions).  sql runs on the database.
function assertNothingLost(sql, acked) {
  const stored = new Set(sql("SELECT s.token || '/' || t.public_id FROM trials t JOIN sessions s"
    + ' ON s.id = t.session WHERE t.answered_at IS NOT NULL').split('\n'));
  const lost = acked.filter((a) => !stored.has(a));
  assert.deepEqual(lost, [], `${lost.length} of ${acked.length} acknowledged answers lost`);
  const bad = sql('SELECT count(*) FROM batch_triplets bt WHERE'
    + " bt.n_pending <> (SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
    + "  WHERE t.triplet = bt.id AND t.kind = 'test' AND s.state <> 'done')"
    + " OR bt.n_accepted <> (SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
    + "  WHERE t.triplet = bt.id AND t.kind = 'test' AND s.outcome = 'accepted')");
  assert.equal(bad, '0', 'batch counters agree with the trials');
  assert.ok(Number(sql("SELECT count(*) FROM sessions WHERE outcome = 'accepted'")) > 0);
}

// 20 kill -9s while 24 participants answer flat out.
test('20 kill -9s under load lose no acknowledged answer and keep batch counters consistent', { timeout: 180000 }, async () => {
  const exp = makeExperiment({
    n: 10,
    protocol: { delay_ms: 5, test_trials: 6, validation_trials: 1, validation_min_consistency: 0 },
    sampling: { batch_size: 40, responses_per_triplet: 3, max_iterations: 1000 },
  });
  const { srv, acked, errors } = await answerUnderKills(exp, 20);
  try {
    assert.equal(errors, 0, 'no request was refused');
    assert.ok(acked.length >= 100, `load: ${acked.length} acknowledged answers`);
    await srv.stop('SIGKILL');
    assertNothingLost((q) => execFileSync('sqlite3', [exp.db, q], { encoding: 'utf8' }).trim(), acked);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

// The adaptive selector with early start (server/README.md, Batches): kill -9s
// land while the next batch is being chosen ahead or just after; nothing is
// lost, every batch index exists once and in order, each adaptive batch has
// exactly one fit row, and each says how it was chosen.
test('kill -9s during early-start refits lose nothing and keep every batch record honest', { timeout: 180000 }, async () => {
  const exp = makeExperiment({
    n: 12,
    protocol: { delay_ms: 5, test_trials: 6, validation_trials: 1, validation_min_consistency: 0 },
    sampling: { selector: 'adaptive', batch_size: 12, responses_per_triplet: 4, max_iterations: 1000,
                min_mean_info_gain: 0, early_start: 0.1, early_margin: 0 },
  });
  // 24 participants answering every ~200 ms: a batch's 48 answers take about
  // half a second, so the scheduler's 100 ms check sees it between 10% and
  // the half accepted at which, served out, it completes (at full speed on a
  // quiet machine a batch completed between checks).
  const batches = async (url) => (await admin(url, '/api/v1/admin/status')).json.batches.length;
  const { srv, acked, errors } = await answerUnderKills(exp, 12, async (url) => (await batches(url)) >= 6, 200);
  try {
    assert.equal(errors, 0, 'no request was refused');
    await srv.stop('SIGKILL');
    const sql = (q) => execFileSync('sqlite3', [exp.db, q], { encoding: 'utf8' }).trim();
    assertNothingLost(sql, acked);
    const n = Number(sql('SELECT count(*) FROM batches'));
    assert.ok(n >= 6, `${n} batches`);
    assert.equal(sql('SELECT max(idx) FROM batches'), String(n), 'batch indexes 1..n, once each');
    assert.equal(sql("SELECT count(*) FROM batches WHERE idx < (SELECT max(idx) FROM batches) AND state <> 'complete'"), '0');
    // One fit row per adaptive batch (a redo replaced, never duplicated).
    assert.equal(sql("SELECT count(*) FROM batches b WHERE b.selector = 'adaptive' AND"
      + " (SELECT count(*) FROM embeddings e WHERE e.kind = 'batch' AND e.batch = b.idx) <> 1"), '0');
    // Every batch after the first records its schedule; some were chosen ahead.
    const sched = sql("SELECT json_extract(metrics, '$.schedule.early'), json_extract(metrics, '$.schedule.batch_share')"
      + ' FROM batches WHERE idx > 1').split('\n').map((l) => l.split('|').map(Number));
    for (const [early, share] of sched) {
      assert.ok(early === 0 || early === 1, 'schedule.early recorded');
      assert.ok(early ? share >= 0.1 && share < 1 : share >= 0.5 && share <= 1, `share ${share} fits early ${early}`);
    }
    assert.ok(sched.some(([early]) => early === 1), 'some batch was chosen ahead');
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
