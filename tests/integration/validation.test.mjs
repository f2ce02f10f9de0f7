// validation.test.mjs: validation that measures the worker, not the triplet
// (paper §4, validation trials; server/README.md, Participant protocol), end to
// end: an adaptive study through the real server, played by `triad simulate`
// with honest (diligent) workers and three kinds of script, no training trials
// so that validation alone must tell them apart. Honest workers are kept, every
// validation trial repeats a triplet of a random batch (an anchor, never one
// adaptive selection chose for being ambiguous), and the scripts are rejected.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { makeExperiment, startServer, admin, parseCsv, simulate } from './helpers.mjs';

test('adaptive study: honest workers kept, repeats are random-batch anchors, scripts rejected', async () => {
  const exp = makeExperiment({
    n: 15,
    protocol: { delay_ms: 5, training_trials: 0, test_trials: 30, validation_trials: 10, validation_min_consistency: 0.8 },
    sampling: { selector: 'adaptive', batch_size: 60, responses_per_triplet: 2, max_iterations: 4, min_mean_info_gain: 0, lambda: 2, seed: 8 },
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
    // Honest workers: at most two of about 30 rejected.  In 14 runs (8 with
    // the ASan build, whose slower fits screen the first sessions against a
    // crowd of one answer, 45% of them scripts) 4 of 441 honest sessions
    // failed.  With a fixed 3.09 agreement threshold it was 4 of 8 ASan runs
    // failing, up to 4 honest sessions each.
    assert.ok(t.diligent.sessions >= 12, msg);
    assert.ok(t.diligent.sessions - t.diligent.accepted <= 2, msg);
    // Scripts, under the fair rule (server/README.md "Screening"): a random
    // clicker passes where 30 trials against a thin reference cannot tell it
    // from an honest worker at both error rates (11 of 137 in the 14 runs);
    // position clickers fail the position test (0 of 66 accepted) and
    // inconsistent workers their repeats (0 of 126).
    assert.ok(t.random.sessions >= 3 && t.random.accepted <= 2, msg);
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
    // Every validation trial repeats a test trial of the same session whose
    // triplet is from a random batch.
    const random = new Set(batches.filter((b) => b.selector === 'random').map((b) => b.index));
    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv')).text);
    const byTrial = new Map(rows.map((r) => [`${r.session} ${r.trial_index}`, r]));
    const vals = rows.filter((r) => r.kind === 'validation');
    assert.ok(vals.length >= 10 * t.diligent.accepted, `${vals.length} validation rows`);
    for (const v of vals) {
      const o = byTrial.get(`${v.session} ${v.repeat_of}`);
      assert.ok(o && o.kind === 'test', JSON.stringify(v));
      assert.ok(random.has(Number(o.batch)), `validation of session ${v.session} repeats a triplet of batch ${o.batch}`);
    }
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
