// random_fit.test.mjs: a study run by the random selector has a result. The
// server refits after every batch whatever the selector (the random one still
// draws at random) and, at the end, stores the final embedding with final_cv's
// λ curve: a 15-stimulus `triad init` study simulated to convergence, and a
// three-batch random study whose batches 2 and 3 carry the refit's figures.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { makeExperiment, startServer, admin, simulate, sleep, BIN } from './helpers.mjs';
import { writeStimulus } from './png.mjs';

const STATIC = fileURLToPath(new URL('../../static', import.meta.url));

async function converged(url, ms = 240000) {
  const end = Date.now() + ms;
  for (;;) {
    const s = (await admin(url, '/api/v1/admin/status')).json;
    if (s.experiment.state === 'converged') return s;
    if (Date.now() > end) throw new Error('not converged: ' + JSON.stringify(s.experiment));
    await sleep(200);
  }
}

test('a 15-stimulus triad init study (random selector) ends with a final embedding and a CV curve', { timeout: 600000 }, async () => {
  const tmp = mkdtempSync(join(tmpdir(), 'triad-rfit-'));
  try {
    mkdirSync(join(tmp, 'src'));
    const src = Array.from({ length: 15 }, (_, i) => {
      const f = join(tmp, 'src', `img-${i}.png`);
      writeStimulus(f, i, 15, 16);
      return f;
    });
    const dir = join(tmp, 'study');
    const r = spawnSync(BIN, ['init', dir, '--static', STATIC, '--size', '16', '--stimuli', ...src], { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    const cfg = JSON.parse(readFileSync(join(dir, 'config.json'), 'utf8'));
    assert.equal(cfg.sampling.selector, 'random');
    assert.equal(cfg.sampling.final_cv, true);
    // What init wrote, but quick: a short delay, a free port, a fixed seed.
    cfg.protocol.delay_ms = 2;
    cfg.sampling.seed = 7;
    cfg.listen.port = 0;
    cfg.admin_token_env = 'TRIAD_TEST_TOKEN';
    writeFileSync(join(dir, 'config.json'), JSON.stringify(cfg, null, 2));
    const srv = await startServer(join(dir, 'config.json'), { timeoutMs: 60000 });
    try {
      const perSession = cfg.protocol.test_trials;
      const need = Math.ceil((cfg.sampling.batch_size * cfg.sampling.responses_per_triplet) / perSession);
      const sim = await simulate(srv.url, ['--workers', String(need + 12), '--type', 'diligent', '--noise', '0.05', '--concurrency', '4', '--seed', '3', '--quiet'], { timeoutMs: 500000 });
      assert.ok(sim.out.outcomes.accepted >= need, JSON.stringify(sim.out));
      await converged(srv.url);
      // The final fit: stored, exported, and the λ curve of the final CV.
      const emb = (await admin(srv.url, '/api/v1/admin/embedding')).json;
      assert.ok(emb.final, 'a final embedding: ' + JSON.stringify(emb).slice(0, 300));
      assert.ok(emb.final.dims >= 1, JSON.stringify(emb.final).slice(0, 300));
      const csv = await admin(srv.url, '/api/v1/admin/export/embedding.csv');
      assert.equal(csv.status, 200, csv.text);
      assert.equal(csv.text.trim().split('\n').length, 1 + 15, 'a header and one row per stimulus');
      const conv = (await admin(srv.url, '/api/v1/admin/convergence')).json;
      assert.ok(conv.lambda_cv, 'a λ curve');
      assert.ok(conv.lambda_cv.lambda.length >= 3);
      assert.ok(conv.lambda_cv.validation_error_mean.every((v) => v === null || (v >= 0 && v <= 1)));
      assert.ok(conv.lambda_cv.best_lambda > 0);
      assert.match(srv.stderr(), /random: final cross-validation: best lambda/);
      assert.match(srv.stderr(), /random: final embedding from \d+ responses: \d+-D/);
    } finally {
      await srv.stop();
    }
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});

test('a random study refits after every batch and stores the fit as the adaptive selector does', { timeout: 300000 }, async () => {
  const exp = makeExperiment({
    n: 10,
    protocol: { delay_ms: 2, training_trials: 2, training_max_errors: 0, test_trials: 20, validation_trials: 2, validation_min_consistency: 0.5 },
    sampling: { selector: 'random', batch_size: 40, responses_per_triplet: 2, max_iterations: 3, lambda: 2, final_cv: false, seed: 4 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '30', '--type', 'diligent', '--noise', '0.05', '--concurrency', '3', '--seed', '6', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr + srv.stderr());
    await converged(srv.url, 120000);
    const b = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.deepEqual(b.map((x) => x.selector), ['random', 'random', 'random']);
    for (const x of b.slice(1)) {
      assert.equal(x.fallback, null);
      assert.ok(x.metrics.dims >= 1, JSON.stringify(x.metrics));
      assert.ok(x.metrics.lambda > 0 && x.metrics.responses > 0, JSON.stringify(x.metrics));
      assert.ok(x.triplets.every((t) => t.info_gain === undefined), 'random picks carry no score');
    }
    const conv = (await admin(srv.url, '/api/v1/admin/convergence')).json;
    assert.ok(conv.series.filter((s) => typeof s.training_error === 'number').length >= 2, JSON.stringify(conv.series));
    const emb = (await admin(srv.url, '/api/v1/admin/embedding')).json;
    assert.ok(emb.current && emb.final, 'the current and the final embedding');
    assert.match(srv.stderr(), /random: batch 2: fit \d+ ms/);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

// λ follows the number of responses (sampling.lambda_power): the shipped dry
// run, as the top-level README plays it, converges with every batch the
// adaptive selector's own and no "K is zero" fallback.
test('config/dry-run.json, played as the README says, converges with no fallback', { timeout: 600000 }, async () => {
  const repo = fileURLToPath(new URL('../..', import.meta.url));
  const tmp = mkdtempSync(join(tmpdir(), 'triad-dry-'));
  try {
    const cfg = JSON.parse(readFileSync(join(repo, 'config', 'dry-run.json'), 'utf8'));
    cfg.listen.port = 0;
    cfg.public_url = '';
    cfg.database = join(tmp, 'dry-run.db');
    cfg.static_dir = join(repo, 'static');
    cfg.admin_token_env = 'TRIAD_TEST_TOKEN';
    cfg.sampling.seed = 11;
    writeFileSync(join(tmp, 'config.json'), JSON.stringify(cfg, null, 2));
    const srv = await startServer(join(tmp, 'config.json'), { timeoutMs: 60000 });
    try {
      await simulate(srv.url, ['--workers', '130', '--concurrency', '3', '--type', 'diligent:0.8,random:0.1,inconsistent:0.05,biased:0.05', '--seed', '4', '--quiet'], { timeoutMs: 500000 });
      const st = await converged(srv.url);
      assert.equal(st.batches.length, cfg.sampling.max_iterations);
      const b = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
      assert.deepEqual(b.map((x) => x.fallback), b.map(() => null), srv.stderr());
      assert.deepEqual(b.slice(1).map((x) => x.selector), b.slice(1).map(() => 'adaptive'));
      // The refits' λ grows with the responses, and each reports its dimension.
      const lams = b.slice(1).map((x) => x.metrics.lambda);
      for (let i = 1; i < lams.length; i++) assert.ok(lams[i] > lams[i - 1], JSON.stringify(lams));
      assert.ok(lams[0] < cfg.sampling.lambda, JSON.stringify(lams));
      for (const x of b.slice(1)) assert.ok(x.metrics.dims >= 1);
      assert.doesNotMatch(srv.stderr(), /K is zero/);
      const emb = (await admin(srv.url, '/api/v1/admin/embedding')).json;
      assert.ok(emb.final && emb.final.dims >= 1);
    } finally {
      await srv.stop();
    }
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});

