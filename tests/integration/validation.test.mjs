// validation.test.mjs: validation that measures the worker, not the triplet
// (paper §4, validation trials; server/README.md, Participant protocol), end to
// end: an adaptive study through the real server, played by `triad simulate`
// with honest (diligent) workers and three kinds of script, no training trials
// so that validation alone must tell them apart. Honest workers are kept, a
// session that started while its adaptive batch was young repeats triplets of
// a random batch (anchors, never ones adaptive selection chose for being
// ambiguous), and the scripts are rejected.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { makeExperiment, startServer, admin, parseCsv, simulate, playSession, sleep } from './helpers.mjs';

test('adaptive study: honest workers kept, repeats are anchors where a session has them, scripts rejected', async () => {
  const exp = makeExperiment({
    n: 15,
    protocol: { delay_ms: 5, training_trials: 0, test_trials: 30, validation_trials: 10, validation_min_consistency: 0.8 },
    sampling: { selector: 'adaptive', batch_size: 60, responses_per_triplet: 2, max_iterations: 6, min_mean_info_gain: 0, lambda: 2, seed: 8 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '400', '--type', 'diligent:0.55,random:0.15,biased:0.15,inconsistent:0.15',
      '--noise', '0.1', '--concurrency', '4', '--seed', '3', '--quiet', '--sessions', join(exp.dir, 'sessions.tsv')]);
    assert.equal(sim.out.errors, 0, sim.stderr);
    const t = sim.out.types;
    const msg = JSON.stringify(sim.out);
    // The study ran its adaptive batches.
    const batches = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.ok(batches.length >= 3 && batches.slice(1).some((b) => b.selector === 'adaptive'), JSON.stringify(batches.map((b) => b.selector)));
    // Honest workers: at most two of about 34 rejected.  Over 40 seeds of
    // this study 5 of 1,363 honest sessions failed, at most 1 in a run
    // (before batches opened once served out, over 76 seeds of a 4-batch
    // study, 24 with the ASan build, whose slower fits screen the first
    // sessions against a crowd of one answer: 8 of 2,446, at most 2).
    assert.ok(t.diligent.sessions >= 12, msg);
    assert.ok(t.diligent.sessions - t.diligent.accepted <= 2, msg);
    // Scripts, under the fair rule (server/README.md "Screening"): a random
    // clicker passes where 30 trials against a thin reference cannot tell it
    // from an honest worker at both error rates: 11 of 375 over the 40
    // seeds, at most 2 in a run (34 of 663 and once 3 in a run before).
    // Position clickers fail the position test and inconsistent workers
    // their repeats (0 of 712 accepted).
    assert.ok(t.random.sessions >= 3 && t.random.accepted <= 3, msg);
    // ... and one that passes is a session the agreement test could not
    // judge at the full 0.1%: its threshold was lowered so that an honest
    // worker on the same trials and reference would pass (or there was no
    // reference at all).
    const typeOf = new Map(readFileSync(join(exp.dir, 'sessions.tsv'), 'utf8').trim().split('\n').map((l) => l.split('\t')));
    const parts = (await admin(srv.url, '/api/v1/admin/participants')).json.participants;
    for (const p of parts.filter((x) => x.outcome === 'accepted' && typeOf.get(x.worker_id) !== 'diligent'))
      assert.ok(p.screening.agreement_basis === 'none' || p.screening.agreement_min < 3.09, typeOf.get(p.worker_id) + ' ' + JSON.stringify(p));
    assert.ok(t.biased.sessions >= 2 && t.biased.accepted === 0, msg);
    for (const p of parts.filter((x) => typeOf.get(x.worker_id) === 'biased'))
      assert.equal(p.decided_by, 'positions', JSON.stringify(p));
    assert.ok(t.inconsistent.sessions >= 3 && t.inconsistent.accepted === 0, msg);
    // Every validation trial repeats a test trial of the same session, and
    // one whose triplet is from a random batch (an anchor) whenever the
    // session has an earlier one not yet repeated; some sessions of the
    // adaptive batches had anchors.
    const random = new Set(batches.filter((b) => b.selector === 'random').map((b) => b.index));
    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv')).text);
    const byTrial = new Map(rows.map((r) => [`${r.session} ${r.trial_index}`, r]));
    const isAnchor = (r) => r.kind === 'test' && random.has(Number(r.batch));
    const hasAnchor = new Set(rows.filter(isAnchor).map((r) => r.session));
    const inAdaptive = new Set(rows.filter((r) => r.kind === 'test' && !random.has(Number(r.batch))).map((r) => r.session));
    assert.ok([...inAdaptive].some((x) => hasAnchor.has(x)), 'no session of an adaptive batch had anchors');
    const vals = rows.filter((r) => r.kind === 'validation');
    assert.ok(vals.length >= 10 * t.diligent.accepted, `${vals.length} validation rows`);
    const open = new Map(); // session -> its anchors served and not yet repeated
    for (const r of [...rows].sort((a, b) => a.session - b.session || a.trial_index - b.trial_index)) {
      const mine = open.get(r.session) || new Set();
      open.set(r.session, mine);
      if (isAnchor(r)) mine.add(r.trial_index);
      if (r.kind !== 'validation') continue;
      const o = byTrial.get(`${r.session} ${r.repeat_of}`);
      assert.ok(o && o.kind === 'test', JSON.stringify(r));
      if (mine.size > 0)
        assert.ok(isAnchor(o), `validation of session ${r.session} repeats a triplet of batch ${o.batch}`);
      mine.delete(o.trial_index);
    }
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

// Under the fair rule a session takes anchors only if it starts its test
// trials in the batch while the batch is young (a triplet of it served to
// nobody yet): its own triplets would have no other answer to judge it by.
// Played one session at a time: batch 2 has 20 triplets x 2 answers; each
// anchored session serves 10 - 2 of them, so sessions 1-3 of the batch (24
// served) take anchors and the later ones none, repeating their own test
// trials (batch 2 completes when each of its triplets has its 2 answers);
// one of those, paused while batch 2 completes, takes its anchors in batch 3,
// young again.
test('anchors only for sessions that start while the adaptive batch is young', async () => {
  const exp = makeExperiment({
    n: 10,
    protocol: { delay_ms: 5, training_trials: 0, test_trials: 10, validation_trials: 2 },
    sampling: { selector: 'adaptive', batch_size: 20, responses_per_triplet: 2, max_iterations: 3, min_mean_info_gain: 0, lambda: 2, lambda_power: 0, seed: 4 },
  });
  const srv = await startServer(exp.config);
  try {
    const batchesNow = async () => (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    const play = async (worker, opts = {}) => {
      const r = await playSession(srv.url, worker, { delayMs: 5, ...opts });
      if (r.outcome !== null) assert.equal(r.outcome, 'accepted', JSON.stringify(r.done));
      return r;
    };
    // Waits for the batch after `index` once that one is complete.
    const nextBatch = async (index) => {
      for (let i = 0; i < 1200; i++) {
        const b = await batchesNow();
        if (b[index - 1].state === 'complete' && b.length > index) return b[index];
        await sleep(25);
      }
      throw new Error(`no batch after ${index}`);
    };
    let w = 0;
    // Batch 1 (random, 40 answers) and the fit that makes batch 2; the last of
    // these sessions goes on into batch 2 once batch 1 is served out.
    const inB1 = new Set();
    while ((await batchesNow())[0].state !== 'complete') {
      inB1.add(`young-${w}`);
      await play(`young-${w++}`);
    }
    const b2 = await nextBatch(1);
    assert.equal(b2.selector, 'adaptive');
    for (let k = 0; k < 3; k++) await play(`young-${w++}`);
    const paused = await play('young-paused', { stopAfter: 3 });
    while ((await batchesNow())[1].state !== 'complete') await play(`young-${w++}`);
    const b3 = await nextBatch(2);
    assert.equal(b3.selector, 'adaptive');
    await play('young-paused', { session: paused.session });

    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv')).text);
    const tests = (s) => rows.filter((r) => r.session === s && r.kind === 'test').sort((a, b) => a.trial_index - b.trial_index);
    // The sessions that started their test trials in batch 2.
    const sid = [...new Set(rows.filter((r) => r.kind === 'test' && Number(r.batch) === b2.index && !inB1.has(r.worker_id)).map((r) => r.session))];
    sid.sort((a, b) => Number(a) - Number(b)); // the order they started in, one at a time
    // Anchors (batch-1 triplets) before the session's first batch-2 trial.
    const anchoredInB2 = sid.map((s) => {
      const batchesOf = tests(s).map((r) => Number(r.batch));
      const anchor = batchesOf.indexOf(1);
      return anchor >= 0 && anchor < batchesOf.indexOf(b2.index);
    });
    assert.ok(anchoredInB2.length >= 6, `sessions of batch 2: ${sid}`);
    assert.deepEqual(anchoredInB2, anchoredInB2.map((_, i) => i < 3), `sessions of batch 2: ${sid}`);
    // A session without anchors repeats its own test trials.
    const byTrial = new Map(rows.map((r) => [`${r.session} ${r.trial_index}`, r]));
    const bare = sid.filter((_, i) => !anchoredInB2[i]);
    const pausedId = bare[0];
    // (One still answering when batch 2 is served out goes on into batch 3,
    // which gives it anchors as it does the paused one below.)
    for (const s of bare.slice(1).filter((x) => !tests(x).some((r) => Number(r.batch) === b3.index)))
      for (const v of rows.filter((r) => r.session === s && r.kind === 'validation'))
        assert.equal(Number(byTrial.get(`${s} ${v.repeat_of}`).batch), b2.index);
    // The paused one: batch 2's triplets, then, once batch 3 is current,
    // anchors before its batch-3 triplets.
    const pt = tests(pausedId).map((r) => Number(r.batch));
    const after2 = pt.lastIndexOf(b2.index) + 1;
    assert.ok(after2 > 0 && pt.slice(0, after2).every((b) => b === b2.index), pt.join(' '));
    assert.equal(pt[after2], 1, pt.join(' '));
    assert.ok(pt.slice(after2).every((b) => b === 1 || b === b3.index) && pt.includes(b3.index), pt.join(' '));
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
