// adaptive.test.mjs: the adaptive selector end to end (paper §4, adaptive
// sampling): `triad simulate` plays whole HITs over HTTP until the experiment
// converges; the admin endpoints show one entry per batch with its information
// gain and the embedding used, and the final embedding by stimulus id.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { writeFileSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { makeExperiment, startServer, api, admin, sleep, BIN, TOKEN } from './helpers.mjs';

// GET with the admin token, the body as text.
async function adminText(url, path) {
  const r = await fetch(url + path, { headers: { Authorization: 'Bearer ' + TOKEN } });
  return { status: r.status, type: r.headers.get('content-type'), disposition: r.headers.get('content-disposition'), text: await r.text() };
}

// GET with the admin token, the body as bytes.
async function adminBytes(url, path) {
  const r = await fetch(url + path, { headers: { Authorization: 'Bearer ' + TOKEN } });
  return { status: r.status, type: r.headers.get('content-type'), disposition: r.headers.get('content-disposition'), bytes: Buffer.from(await r.arrayBuffer()) };
}

// embedding.csv -> {header, rows: {id: {index, x: [..]}}}
function embeddingCsv(text) {
  const lines = text.trim().split(/\r?\n/);
  const header = lines[0].split(',');
  const rows = {};
  for (const l of lines.slice(1)) {
    const f = l.split(',');
    rows[f[0]] = { index: Number(f[1]), x: f.slice(2).map(Number) };
  }
  return { header, rows };
}

function simulate(url, args) {
  return new Promise((resolve, reject) => {
    execFile(BIN, ['simulate', url, ...args], { timeout: 60000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => {
      if (err && err.code !== 1) return reject(new Error(`simulate: ${err.message} ${stderr}`));
      try { resolve({ code: err ? err.code : 0, out: JSON.parse(stdout), stderr }); } catch (e) { reject(new Error(`simulate output: ${stdout} ${stderr}`)); }
    });
  });
}

// Generous: the final λ cross-validation took 26 s on the shared 2-core machine at load 31.
async function waitFor(fn, what, ms = 90000) {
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
    sampling: { selector: 'adaptive', batch_size: 12, responses_per_triplet: 2, max_iterations: 4, min_mean_info_gain: 0, lambda: 2, lambda_power: 0, seed: 5 },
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
    assert.equal(batches[0].metrics?.ranked_by, undefined, 'batch 1 is drawn, not ranked');
    for (const b of batches.slice(1)) {
      assert.equal(b.selector, 'adaptive');
      assert.equal(b.state, 'complete');
      assert.equal(b.n_triplets, 12);
      assert.ok(b.mean_info_gain > 0 && b.mean_info_gain <= Math.log2(3));
      assert.ok(Math.abs(b.mean_info_gain - b.metrics.mean_info_gain) < 1e-9);
      assert.equal(b.metrics.ranked_by, 'info_gain');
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

    // The embedding CSV exports the stored fits: id, index, dim_1..dim_d.
    for (const which of ['final', 'current']) {
      const c = await adminText(srv.url, '/api/v1/admin/export/embedding.csv?which=' + which);
      assert.equal(c.status, 200, c.text);
      assert.match(c.type, /text\/csv/);
      assert.match(c.disposition, new RegExp('filename="triad-it-embedding-' + which + '\\.csv"'));
      const csv = embeddingCsv(c.text);
      const dims = em.json.final.dims;
      assert.deepEqual(csv.header, ['id', 'index', ...Array.from({ length: dims }, (_, k) => 'dim_' + (k + 1))]);
      assert.equal(Object.keys(csv.rows).length, 10);
      for (let i = 0; i < 10; i++) {
        const row = csv.rows['s' + i];
        assert.equal(row.index, i);
        row.x.forEach((v, k) => assert.ok(Math.abs(v - em.json.final.coordinates['s' + i][k]) < 1e-6));
      }
    }
    assert.equal((await adminText(srv.url, '/api/v1/admin/export/embedding.csv')).status, 200);
    assert.equal((await api(srv.url, 'GET', '/api/v1/admin/export/embedding.csv')).status, 401);

    // Convergence: the refit after each batch; the last one is the final fit.
    const conv = (await admin(srv.url, '/api/v1/admin/convergence')).json;
    assert.equal(conv.series.length, 4);
    assert.equal(conv.series[0].mean_ig, null, 'batch 1 is random');
    conv.series.forEach((row, i) => {
      assert.equal(row.batch, i + 1);
      assert.equal(row.fit, i < 3 ? 'batch' : 'final');
      assert.ok(row.training_error >= 0 && row.training_error <= 1, JSON.stringify(row));
      assert.equal(row.lambda, 2);
      assert.equal(row.cv_error, null, 'no final_cv: no cross-validation error');
      if (i > 0) {
        assert.ok(Math.abs(row.mean_ig - batches[i].mean_info_gain) < 1e-9);
        assert.ok(row.responses_fitted > conv.series[i - 1].responses_fitted);
      }
    });
    assert.equal(conv.series[0].training_error, batches[1].embedding.metrics.training_error);
    assert.equal(conv.series[3].dims, em.json.final.dims);
    assert.equal(conv.lambda_cv, null);
    // Admin only.
    assert.equal((await api(srv.url, 'GET', '/api/v1/admin/embedding')).status, 401);
    assert.equal((await api(srv.url, 'GET', '/api/v1/admin/batches')).status, 401);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('sampling.epig_targets ranks the adaptive batches by EPIG; the reported scores stay IG', async () => {
  const exp = makeExperiment({
    n: 10,
    protocol: { delay_ms: 5, training_trials: 2, training_max_errors: 0, test_trials: 6, validation_trials: 1, validation_min_consistency: 0.5 },
    sampling: { selector: 'adaptive', batch_size: 12, responses_per_triplet: 2, max_iterations: 3, min_mean_info_gain: 0, lambda: 2, lambda_power: 0, seed: 5, epig_targets: 40, sample_power: 0 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '50', '--type', 'diligent', '--concurrency', '4', '--seed', '11', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    await waitFor(async () => {
      const s = (await admin(srv.url, '/api/v1/admin/status')).json;
      return s.experiment.state === 'converged' ? s : null;
    }, 'converged');
    const batches = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.equal(batches.length, 3);
    for (const b of batches.slice(1)) {
      assert.equal(b.selector, 'adaptive');
      assert.equal(b.fallback, null);
      assert.equal(b.metrics.ranked_by, 'epig');
      assert.equal(b.n_triplets, 12);
      assert.ok(b.mean_info_gain > 0 && b.mean_info_gain <= Math.log2(3));
      for (const t of b.triplets) assert.ok(t.info_gain >= 0);
    }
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
    sampling: { selector: 'adaptive', batch_size: 20, responses_per_triplet: 1, max_iterations: 10, min_mean_info_gain: 2, lambda: 1, lambda_power: 0, seed: 3, final_cv: true },
  });
  // Before any fit, there is no embedding to export.
  const srv0 = await startServer(exp.config);
  try {
    const r = await adminText(srv0.url, '/api/v1/admin/export/embedding.csv');
    assert.equal(r.status, 404);
    assert.match(JSON.parse(r.text).error.message, /no embedding has been fitted yet/);
    assert.equal((await adminText(srv0.url, '/api/v1/admin/export/embedding.csv?which=final')).status, 404);
  } finally {
    await srv0.stop();
  }
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '6', '--type', 'diligent', '--concurrency', '1', '--seed', '2', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    const em = await waitFor(async () => {
      const e = (await admin(srv.url, '/api/v1/admin/embedding')).json;
      return e.experiment_state === 'converged' ? e : null;
    }, 'converged', 120000); // the final λ CV (101 λ × 10 splits) is slow on a loaded machine
    assert.equal(em.final.batch, 1);
    assert.ok(em.final.mean_ig < 2);
    const b = (await admin(srv.url, '/api/v1/admin/batches')).json.batches;
    assert.equal(b.length, 1, 'no batch after convergence');
    // final_cv: the final fit is at the cross-validated λ; convergence has its
    // held-out error and the λ curve (fractions, as every error there).
    const conv = (await admin(srv.url, '/api/v1/admin/convergence')).json;
    assert.equal(conv.series.length, 1);
    const row = conv.series[0];
    assert.equal(row.fit, 'final');
    const cv = conv.lambda_cv;
    assert.equal(cv.lambda.length, 101);
    assert.equal(cv.best_lambda, em.final.lambda);
    assert.equal(row.lambda, em.final.lambda);
    assert.equal(cv.lambda_configured, 1);
    const best = cv.lambda.indexOf(cv.best_lambda);
    // one name and one unit (fractions) for the curves in the stored metrics and the API
    assert.ok(Math.abs(row.cv_error - cv.validation_error_mean[best]) < 1e-12);
    assert.ok(Math.abs(row.cv_error - em.final.metrics.cv.validation_error_mean[best]) < 1e-12);
    for (const k of ['training_error_mean', 'training_error_sd', 'validation_error_mean', 'validation_error_sd'])
      for (const v of cv[k]) assert.ok(v >= 0 && v <= 1, k + ' ' + v);
    // the one-standard-error rule: the largest λ within one standard error of the minimum
    assert.equal(cv.rule, 'one_se');
    const vm = cv.validation_error_mean, lo = vm.indexOf(Math.min(...vm));
    const se = cv.validation_error_sd[lo] / Math.sqrt(cv.repeats);
    assert.ok(row.cv_error <= vm[lo] + se + 1e-12, 'within one standard error of the minimum');
    for (let k = best + 1; k < vm.length; k++) assert.ok(vm[k] > vm[lo] + se - 1e-12, 'the largest such λ');
    assert.equal(cv.argmin_lambda, cv.lambda[lo]);
    assert.equal(cv.uncertified.length, 101);
    const csv = embeddingCsv((await adminText(srv.url, '/api/v1/admin/export/embedding.csv?which=final')).text);
    assert.equal(csv.header.length, 2 + em.final.dims);
    // the dashboard's figure downloads, drawn by the same code as `triad plot`
    const png = await adminBytes(srv.url, '/api/v1/admin/figures/embedding.png?which=final&dims=1,2');
    assert.equal(png.status, 200);
    assert.equal(png.type, 'image/png');
    assert.equal(png.bytes.subarray(1, 4).toString(), 'PNG');
    assert.equal(png.bytes.readUInt32BE(16), 1800, '6 in at 300 dpi');
    assert.match(png.disposition, /embedding\.png/);
    const svg = await adminBytes(srv.url, '/api/v1/admin/figures/cv.svg');
    assert.equal(svg.status, 200);
    assert.match(svg.bytes.toString(), /<svg/);
    const pdf = await adminBytes(srv.url, '/api/v1/admin/figures/convergence.pdf');
    assert.equal(pdf.status, 200);
    assert.equal(pdf.bytes.subarray(0, 4).toString(), '%PDF');
    assert.equal((await adminBytes(srv.url, '/api/v1/admin/figures/embedding.png?dims=1,99')).status, 400);
    assert.equal((await adminBytes(srv.url, '/api/v1/admin/figures/nope.png')).status, 404);
    assert.equal((await adminBytes(srv.url, '/api/v1/admin/figures/cv.jpg')).status, 404);
    assert.equal((await fetch(srv.url + '/api/v1/admin/figures/cv.png')).status, 401, 'admin only');
    // triad fit --config refits at the study's final (cross-validated) λ, not the config's
    const resp = await adminText(srv.url, '/api/v1/admin/export/responses.csv?cleaned=1');
    writeFileSync(join(exp.dir, 'cleaned.csv'), resp.text);
    const fit = await new Promise(res => execFile(BIN, ['fit', '--config', exp.config, '--out', join(exp.dir, 'refit'),
      join(exp.dir, 'cleaned.csv')], (e, out, err) => res({ code: e ? e.code : 0, err })));
    assert.equal(fit.code, 0, fit.err);
    assert.match(fit.err, new RegExp('lambda ' + em.final.lambda + " from the study's final fit"));
    assert.equal(JSON.parse(readFileSync(join(exp.dir, 'refit.json'), 'utf8')).lambda, em.final.lambda);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
