// adaptive.test.mjs: the adaptive selector end to end (issue 4): `triad
// simulate` plays whole HITs over HTTP until the experiment converges; the
// admin endpoints show one entry per batch with its information gain and the
// embedding used, and the final embedding by stimulus id.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { makeExperiment, startServer, api, admin, sleep, BIN } from './helpers.mjs';

function simulate(url, args) {
  return new Promise((resolve, reject) => {
    execFile(BIN, ['simulate', url, ...args], { timeout: 60000 }, (err, stdout, stderr) => {
      if (err && err.code !== 1) return reject(new Error(`simulate: ${err.message} ${stderr}`));
      try { resolve({ code: err ? err.code : 0, out: JSON.parse(stdout), stderr }); } catch (e) { reject(new Error(`simulate output: ${stdout} ${stderr}`)); }
    });
  });
}

async function waitFor(fn, what, ms = 20000) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) throw new Error('timed out waiting for ' + what);
    await sleep(50);
  }
}

test('simulated workers drive adaptive batches to converged; batches and embedding endpoints', async () => {
  const exp = makeExperiment({
    n: 10,
    protocol: { delay_ms: 5, training_trials: 2, training_max_errors: 0, test_trials: 6, validation_trials: 1, validation_min_consistency: 0.5 },
    sampling: { selector: 'adaptive', batch_size: 12, responses_per_triplet: 2, max_iterations: 4, min_mean_info_gain: 0, lambda: 2, seed: 5 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '60', '--type', 'diligent', '--concurrency', '4', '--seed', '11', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    assert.ok(sim.out.outcomes.accepted >= 16, JSON.stringify(sim.out));
    assert.ok(sim.out.refused > 0, 'late workers are refused once it converged');
    const st = await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.experiment.state === 'converged' ? s : null;
    }, 'converged');
    assert.equal(st.batches.length, 4);

    const r = await admin(srv.url, '/api/v1/admin/batches');
    assert.equal(r.status, 200);
    const batches = r.json.batches;
    assert.equal(batches.length, 4);
    assert.equal(batches[0].selector, 'random');
    assert.equal(batches[0].embedding, null);
    for (const b of batches.slice(1)) {
      assert.equal(b.selector, 'adaptive');
      assert.equal(b.state, 'complete');
      assert.equal(b.n_triplets, 12);
      assert.ok(b.mean_info_gain > 0 && b.mean_info_gain <= Math.log2(3));
      assert.ok(Math.abs(b.mean_info_gain - b.metrics.mean_info_gain) < 1e-9);
      for (const t of b.triplets) {
        assert.equal(t.stimuli.length, 3);
        assert.ok(t.info_gain >= 0);
      }
      const e = b.embedding;
      assert.equal(e.kind, 'batch');
      assert.equal(e.batch, b.index);
      assert.equal(Object.keys(e.coordinates).length, 10);
      assert.equal(e.coordinates.s3.length, e.dims);
      assert.equal(e.lambda, 2);
      assert.ok(e.noise > 0 && e.objective > 0);
      assert.equal(e.eigenvalues.length, 10);
      assert.ok(e.metrics.durations_ms.total > 0);
      assert.equal(e.K, undefined, 'K only with ?K=1');
    }
    // Every triplet is asked once over the whole experiment.
    const keys = batches.flatMap((b) => b.triplets.map((t) => [...t.stimuli].sort().join(' ')));
    assert.equal(new Set(keys).size, keys.length);
    const withK = await admin(srv.url, '/api/v1/admin/batches?K=1');
    assert.equal(withK.json.batches[1].embedding.K.length, 10);

    const em = await admin(srv.url, '/api/v1/admin/embedding');
    assert.equal(em.status, 200);
    assert.equal(em.json.experiment_state, 'converged');
    assert.equal(em.json.final.kind, 'final');
    assert.equal(em.json.final.batch, 4);
    assert.equal(Object.keys(em.json.final.coordinates).length, 10);
    assert.ok(Math.abs(em.json.final.variance_explained.reduce((a, b) => a + b, 0) - 1) < 1e-9);
    assert.deepEqual(em.json.current.coordinates, em.json.final.coordinates);
    // Admin only.
    assert.equal((await api(srv.url, 'GET', '/api/v1/admin/embedding')).status, 401);
    assert.equal((await api(srv.url, 'GET', '/api/v1/admin/batches')).status, 401);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('a mean information gain below min_mean_info_gain ends the experiment with a final embedding', async () => {
  // IG never exceeds log2(3) bits, so a threshold of 2 converges at the first refit.
  const exp = makeExperiment({
    n: 8,
    protocol: { delay_ms: 5, training_trials: 2, training_max_errors: 0, test_trials: 6, validation_trials: 1, validation_min_consistency: 0.5 },
    sampling: { selector: 'adaptive', batch_size: 6, responses_per_triplet: 1, max_iterations: 10, min_mean_info_gain: 2, lambda: 1, seed: 3 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '5', '--type', 'diligent', '--concurrency', '1', '--seed', '2', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    const em = await waitFor(async () => {
      const e = (await admin(srv.url, '/api/v1/admin/embedding')).json;
      return e.experiment_state === 'converged' ? e : null;
    }, 'converged');
    assert.equal(em.final.batch, 1);
    assert.ok(em.final.mean_ig < 2);
    const b = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.equal(b.length, 1, 'no batch after convergence');
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
