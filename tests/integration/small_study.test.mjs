// small_study.test.mjs: a small adaptive study does not stall
// (server/README.md, Batches). 12 stimuli give C(12,3) = 220 triplets; batches
// of 100 with 30 test trials would leave batch 3 with the 20 never-asked
// triplets. Every batch is topped up to batch_size, serving falls back to the
// least-answered unseen triplets, and the run goes to `converged`. A failing
// adaptive step (λ so large the fit is zero) gives a random batch recorded as a
// fallback, with its reason, in the API and the server log.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { makeExperiment, startServer, admin, sleep, BIN, TOKEN } from './helpers.mjs';

function simulate(url, args) {
  return new Promise((resolve, reject) => {
    execFile(BIN, ['simulate', url, ...args], { timeout: 120000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => {
      try { resolve({ code: err ? err.code : 0, out: JSON.parse(stdout), stderr }); } catch { reject(new Error(`simulate: ${stdout} ${stderr}`)); }
    });
  });
}

async function waitFor(fn, what, ms = 30000) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) throw new Error('timed out waiting for ' + what);
    await sleep(50);
  }
}

async function smallStudy(rescoreAsked) {
  const exp = makeExperiment({
    n: 12,
    protocol: { delay_ms: 2, training_trials: 2, training_max_errors: 0, test_trials: 30, validation_trials: 3, validation_min_consistency: 0.6 },
    sampling: { selector: 'adaptive', batch_size: 100, responses_per_triplet: 2, max_iterations: 4, min_mean_info_gain: 0, lambda: 2, seed: 3, ...(rescoreAsked === undefined ? {} : { rescore_asked: rescoreAsked }) },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '80', '--type', 'diligent', '--concurrency', '4', '--seed', '5', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr + srv.stderr());
    const st = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.experiment.state === 'converged' ? s : null;
    }, 'converged');
    assert.equal(st.batches.length, 4);
    for (const b of st.batches) {
      assert.equal(b.triplets, 100, 'every batch is topped up to batch_size');
      assert.equal(b.fallback, null);
      assert.equal(b.state, 'complete');
    }
    assert.ok(!/has no triplet/.test(srv.stderr()), 'no session ran out of triplets');
    // The config warns that 4 x 100 triplets exceed the 220 there are.
    assert.ok(st.server_log.warnings >= 1, JSON.stringify(st.server_log));
    assert.ok(st.server_log.recent.some((e) => e.level === 'warn' && /only 220/.test(e.message)), JSON.stringify(st.server_log.recent));
    const b = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.deepEqual(b.map((x) => x.selector), ['random', 'adaptive', 'adaptive', 'adaptive']);
    return { b, log: srv.stderr() };
  } finally {
    await srv.stop();
    exp.cleanup();
  }
}

test('12 stimuli, batch_size 100, test_trials 30, max_iterations 4: adaptive runs to converged', async () => {
  const { b, log } = await smallStudy(undefined);
  // 100 + 100 asked leave 20 never-asked for batch 3: 80 random ones top it up.
  const unscored = b[2].triplets.filter((t) => t.info_gain === undefined).length;
  assert.equal(unscored, 80);
  assert.equal(b[2].metrics.topped_up, 80);
  assert.match(log, /random triplets top it up/);
});

test('the same study with sampling.rescore_asked: asked triplets stay candidates, all scored', async () => {
  const { b } = await smallStudy(true);
  for (const x of b.slice(1)) assert.ok(x.triplets.every((t) => t.info_gain >= 0), 'scored');
});

test('a failed adaptive step gives a random batch recorded as a fallback with its reason', async () => {
  const exp = makeExperiment({
    n: 8,
    protocol: { delay_ms: 2, training_trials: 2, training_max_errors: 0, test_trials: 6, validation_trials: 1, validation_min_consistency: 0 },
    sampling: { selector: 'adaptive', batch_size: 10, responses_per_triplet: 1, max_iterations: 2, min_mean_info_gain: 0, lambda: 1e9, seed: 3 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '8', '--type', 'diligent', '--concurrency', '2', '--seed', '5', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    const st = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.batches.length >= 2 ? s : null;
    }, 'batch 2');
    const b2 = st.batches[1];
    assert.equal(b2.selector, 'random');
    assert.match(b2.fallback, /^adaptive step failed: .*fitted K is zero/);
    const bl = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.equal(bl[1].selector, 'random');
    assert.equal(bl[1].fallback, b2.fallback);
    const conv = (await admin(srv.url, '/api/v1/admin/convergence')).json;
    assert.equal(conv.series[1].fallback, b2.fallback);
    assert.equal(conv.series[0].fallback, null);
    assert.ok(st.server_log.recent.some((e) => e.level === 'warn' && /fallback/.test(e.message)), JSON.stringify(st.server_log));
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('sampling.min_prediction_change ends the study once the embedding has settled', async () => {
  const exp = makeExperiment({
    n: 12,
    protocol: { delay_ms: 2, training_trials: 2, training_max_errors: 0, test_trials: 30, validation_trials: 3, validation_min_consistency: 0.6 },
    sampling: { selector: 'adaptive', batch_size: 100, responses_per_triplet: 2, max_iterations: 6, min_mean_info_gain: 0, min_prediction_change: 0.9, lambda: 2, seed: 3 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '80', '--type', 'diligent', '--concurrency', '4', '--seed', '5', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    const st = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.experiment.state === 'converged' ? s : null;
    }, 'converged');
    // The refit after batch 1 has nothing to compare with; after batch 2 fewer
    // than 90% of the probe triplets changed answer: settled, 2 batches.
    assert.equal(st.batches.length, 2);
    assert.equal(st.batches[1].metrics.prediction_change, null);
    const em = (await admin(srv.url, '/api/v1/admin/embedding')).json;
    assert.ok(em.final.metrics.prediction_change < 0.9, JSON.stringify(em.final.metrics));
    assert.match(srv.stderr(), /the embedding has settled/);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
