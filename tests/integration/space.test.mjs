// space.test.mjs: the perceptual space over HTTP (paper §6–7): GET
// /api/v1/space, /api/v1/space/image and /api/v1/space/brdf on a temporary
// experiment with an embedding file, gray display images and synthetic MERL
// .binary files (no real MERL files here); bad queries; no space (503); the
// space following the experiment to its final embedding; and the `triad space`
// CLI.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { writeFileSync, mkdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { deflateSync } from 'node:zlib';
import { makeExperiment, startServer, api, admin, sleep, BIN, TOKEN } from './helpers.mjs';

// ---- a minimal PNG writer (8-bit gray, filter 0) ----
const CRC = new Int32Array(256).map((_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c;
});
function crc32(buf) {
  let c = -1;
  for (const b of buf) c = CRC[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ -1) >>> 0;
}
function chunk(type, data) {
  const len = Buffer.alloc(4); len.writeUInt32BE(data.length);
  const td = Buffer.concat([Buffer.from(type, 'ascii'), data]);
  const crc = Buffer.alloc(4); crc.writeUInt32BE(crc32(td));
  return Buffer.concat([len, td, crc]);
}
function grayPng(w, h, value) {
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(w, 0); ihdr.writeUInt32BE(h, 4); ihdr[8] = 8; ihdr[9] = 0;
  const raw = Buffer.alloc((w + 1) * h);
  for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) raw[y * (w + 1) + 1 + x] = value(x, y);
  return Buffer.concat([Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]), chunk('IHDR', ihdr),
    chunk('IDAT', deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]);
}
const pngSize = (buf) => ({ sig: buf.subarray(1, 4).toString(), w: buf.readUInt32BE(16), h: buf.readUInt32BE(20), type: buf[25] });

// A MERL .binary: int32 dims, then 3 * prod doubles.
function merl(dims, f) {
  const m = 3 * dims[0] * dims[1] * dims[2];
  const buf = Buffer.alloc(12 + 8 * m);
  dims.forEach((v, k) => buf.writeInt32LE(v, 4 * k));
  for (let q = 0; q < m; q++) buf.writeDoubleLE(f(q), 12 + 8 * q);
  return buf;
}
const DIMS = [3, 4, 5];

// An experiment of n stimuli with an embedding file (3 columns), images and BRDFs.
function spaceExperiment({ n = 6, space = {}, sampling = {}, protocol = {}, brdf = true } = {}) {
  const exp = makeExperiment({ n, sampling, protocol });
  mkdirSync(join(exp.dir, 'display'));
  mkdirSync(join(exp.dir, 'brdf'));
  const ids = [], coordinates = [];
  for (let i = 0; i < n; i++) {
    ids.push(`s${i}`);
    coordinates.push([Math.cos(i), Math.sin(2 * i), 0.1 * i]);
    writeFileSync(join(exp.dir, 'display', `s${i}.png`), grayPng(24, 16, (x, y) => (20 + 30 * i + x + y) & 255));
    if (brdf) writeFileSync(join(exp.dir, 'brdf', `s${i}.binary`), merl(DIMS, (q) => i + q / 100));
  }
  writeFileSync(join(exp.dir, 'fit.json'), JSON.stringify({ ids, dimensions: 3, coordinates, variance_explained: [0.6, 0.3, 0.1, 0, 0, 0].slice(0, n), lambda: 7 }));
  const cfg = { ...exp.cfg, space: { embedding: 'fit.json', images: 'display', ...(brdf ? { brdf_dir: 'brdf' } : {}), ...space } };
  writeFileSync(exp.config, JSON.stringify(cfg, null, 2));
  return { ...exp, ids, coordinates };
}

async function getBytes(url) {
  const r = await fetch(url);
  return { status: r.status, headers: r.headers, buf: Buffer.from(await r.arrayBuffer()) };
}

function run(args) {
  return new Promise((resolve) => {
    execFile(BIN, args, { encoding: 'buffer', timeout: 30000 }, (err, stdout, stderr) =>
      resolve({ code: err ? err.code : 0, stdout, stderr: stderr.toString() }));
  });
}

test('GET /api/v1/space: axes, box, centre, variance kept, source', async () => {
  const exp = spaceExperiment({ space: { dimensions: 4, mu: 1e-4 } });
  const srv = await startServer(exp.config);
  try {
    const r = await api(srv.url, 'GET', '/api/v1/space');
    assert.equal(r.status, 200, r.text);
    const s = r.json;
    assert.equal(s.dimensions, 3, '4 asked, capped by the 3 columns of the fit');
    assert.equal(s.embedding_dimensions, 3);
    assert.equal(s.n, 6);
    assert.equal(s.mu, 1e-4, 'space.mu fixes the nugget');
    assert.ok(s.length_scale > 0);
    // l chosen by leave-one-out over the 21 length scales, μ as configured
    assert.equal(s.loo.candidates, 21);
    assert.equal(s.loo.chosen, true);
    assert.ok(s.loo.rmse > 0 && s.loo.nearest_rmse > 0 && s.loo.better_share >= 0 && s.loo.better_share <= 1);
    assert.ok(Math.abs(s.variance_kept - 1) < 1e-12);
    assert.equal(s.source.kind, 'file');
    assert.equal(s.source.lambda, 7);
    assert.deepEqual(s.image, { width: 24, height: 16, channels: 1 });
    assert.equal(s.brdf, true);
    for (let c = 0; c < 3; c++) {
      const col = exp.coordinates.map((x) => x[c]);
      assert.ok(Math.abs(s.axes[c].min - Math.min(...col)) < 1e-12);
      assert.ok(Math.abs(s.axes[c].max - Math.max(...col)) < 1e-12);
      assert.ok(Math.abs(s.centre[c] - (s.axes[c].min + s.axes[c].max) / 2) < 1e-12);
    }
    assert.deepEqual(s.stimuli.map((p) => p.id), exp.ids);
    assert.equal(typeof s.version, 'string');
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('GET /api/v1/space/image: PNG at a point, sizes, caching, bad queries', async () => {
  const exp = spaceExperiment({ space: { dimensions: 2 } });
  const srv = await startServer(exp.config);
  try {
    const s = (await api(srv.url, 'GET', '/api/v1/space')).json;
    assert.equal(s.dimensions, 2);
    const x = s.centre.join(',');
    const a = await getBytes(`${srv.url}/api/v1/space/image?x=${x}`);
    assert.equal(a.status, 200);
    assert.equal(a.headers.get('content-type'), 'image/png');
    assert.deepEqual(pngSize(a.buf), { sig: 'PNG', w: 24, h: 16, type: 0 });
    assert.equal(a.headers.get('cache-control'), 'no-store', 'no version, no caching');
    const b = await getBytes(`${srv.url}/api/v1/space/image?x=${x}&size=48&v=${encodeURIComponent(s.version)}`);
    assert.deepEqual(pngSize(b.buf), { sig: 'PNG', w: 48, h: 32, type: 0 });
    assert.match(b.headers.get('cache-control'), /max-age/);
    const again = await getBytes(`${srv.url}/api/v1/space/image?x=${x}&size=48`);
    assert.ok(again.buf.equals(b.buf), 'the same point gives the same bytes (from the cache)');
    // The CLI makes the same image.
    const out = join(exp.dir, 'cli.png');
    const cli = await run(['space', 'image', '--config', exp.config, '--at', x, '--size', '48', '-o', out]);
    assert.equal(cli.code, 0, cli.stderr);
    assert.ok(readFileSync(out).equals(b.buf));
    for (const [q, msg] of [['x=1', /exactly 2/], ['x=1,2,3', /exactly 2/], ['x=a,b', /exactly 2/], ['x=1,nan', /exactly 2/],
      ['', /coordinates/], [`x=${x}&size=8`, /size/], [`x=${x}&size=20000`, /size/], [`x=${x}&size=12px`, /size/]]) {
      const r = await api(srv.url, 'GET', `/api/v1/space/image?${q}`);
      assert.equal(r.status, 400, q);
      assert.equal(r.json.error.code, 'bad_request');
      assert.match(r.json.error.message, msg, q);
    }
    assert.equal((await api(srv.url, 'POST', '/api/v1/space', {})).status, 405);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('GET /api/v1/space/brdf: a valid .binary; at a stimulus its own BRDF', async () => {
  const exp = spaceExperiment();
  const srv = await startServer(exp.config);
  try {
    const s = (await api(srv.url, 'GET', '/api/v1/space')).json;
    const p = s.stimuli[4].x.join(',');
    const r = await getBytes(`${srv.url}/api/v1/space/brdf?x=${p}`);
    assert.equal(r.status, 200);
    assert.equal(r.headers.get('content-type'), 'application/octet-stream');
    assert.match(r.headers.get('content-disposition'), /\.binary/);
    const m = 3 * DIMS[0] * DIMS[1] * DIMS[2];
    assert.equal(r.buf.length, 12 + 8 * m);
    assert.deepEqual([0, 1, 2].map((k) => r.buf.readInt32LE(4 * k)), DIMS);
    // stimulus k's BRDF is k + q/100: the export is the convex blend with the
    // image's weights, Σ w_k k + q/100, and at stimulus 4 mostly stimulus 4
    // (the nugget smooths; analysis/README.md "The perceptual space's targets")
    const c = r.buf.readDoubleLE(12) - 0;
    for (let q = 0; q < m; q += 7) assert.ok(Math.abs(r.buf.readDoubleLE(12 + 8 * q) - (c + q / 100)) < 1e-9);
    assert.ok(c >= 0 && c <= s.n - 1 && Math.abs(c - 4) < 0.5, `blend index ${c}`);
    assert.ok(s.loo && s.loo.rmse > 0 && s.loo.candidates > 1 && s.blend === 'convex', JSON.stringify(s.loo));
    assert.equal((await api(srv.url, 'GET', '/api/v1/space/brdf?x=1')).status, 400);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
  // BRDFs named by stimuli[].data instead of space.brdf_dir
  const exp3 = spaceExperiment();
  const cfg3 = JSON.parse(readFileSync(exp3.config, 'utf8'));
  delete cfg3.space.brdf_dir;
  cfg3.stimuli = cfg3.stimuli.map((st) => ({ ...st, data: `brdf/${st.id}.binary` }));
  writeFileSync(exp3.config, JSON.stringify(cfg3));
  const srv3 = await startServer(exp3.config);
  try {
    const s = (await api(srv3.url, 'GET', '/api/v1/space')).json;
    assert.equal(s.brdf, true);
    const r = await getBytes(`${srv3.url}/api/v1/space/brdf?x=${s.stimuli[2].x.join(',')}`);
    assert.equal(r.status, 200);
    assert.ok(Math.abs(r.buf.readDoubleLE(12 + 8 * 5) - (2 + 5 / 100)) < 0.5);
  } finally {
    await srv3.stop();
    exp3.cleanup();
  }
  // without BRDF files: 404
  const exp2 = spaceExperiment({ brdf: false });
  const srv2 = await startServer(exp2.config);
  try {
    const r = await api(srv2.url, 'GET', '/api/v1/space/brdf?x=0,0,0');
    assert.equal(r.status, 404);
    assert.match(r.json.error.message, /brdf/i);
  } finally {
    await srv2.stop();
    exp2.cleanup();
  }
});

test('no space configured: 503 with a reason; a broken space config stops the start', async () => {
  const exp = makeExperiment();
  const srv = await startServer(exp.config);
  try {
    for (const path of ['/api/v1/space', '/api/v1/space/image?x=0', '/api/v1/space/brdf?x=0']) {
      const r = await api(srv.url, 'GET', path);
      assert.equal(r.status, 503, path);
      assert.match(r.json.error.message, /space/);
    }
  } finally {
    await srv.stop();
    exp.cleanup();
  }
  const zero = spaceExperiment({ space: { dimensions: 0 } });
  try {
    const { runFailing } = await import('./helpers.mjs');
    const r = await runFailing(zero.config);
    assert.notEqual(r.code, 0);
    assert.match(r.stderr, /space\.dimensions: must be an integer in \[1, 1000\]/);
  } finally {
    zero.cleanup();
  }
  const bad = spaceExperiment({ space: { images: 'nowhere' } });
  try {
    const { runFailing } = await import('./helpers.mjs');
    const r = await runFailing(bad.config);
    assert.notEqual(r.code, 0);
    assert.match(r.stderr, /nowhere\/s0\.png/);
  } finally {
    bad.cleanup();
  }
});

test('the space follows the experiment: the final embedding takes over at convergence', async () => {
  const exp = spaceExperiment({
    n: 8,
    brdf: false,
    protocol: { delay_ms: 5, training_trials: 2, training_max_errors: 0, test_trials: 6, validation_trials: 1, validation_min_consistency: 0.5 },
    sampling: { selector: 'adaptive', batch_size: 10, responses_per_triplet: 2, max_iterations: 2, min_mean_info_gain: 0, lambda: 1, seed: 5 },
  });
  const srv = await startServer(exp.config);
  try {
    const first = (await api(srv.url, 'GET', '/api/v1/space')).json;
    assert.equal(first.source.kind, 'file');
    const sim = await new Promise((resolve, reject) => execFile(BIN, ['simulate', srv.url, '--workers', '40', '--type', 'diligent',
      '--concurrency', '4', '--seed', '3', '--quiet'], { timeout: 60000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) =>
      (err && err.code !== 1 ? reject(new Error(stderr)) : resolve(stdout))));
    assert.ok(sim);
    let s;
    const end = Date.now() + 30000;
    for (;;) {
      s = (await api(srv.url, 'GET', '/api/v1/space')).json;
      if (s.source?.kind === 'final' || Date.now() > end) break;
      await sleep(200);
    }
    assert.equal(s.source.kind, 'final', 'the converged experiment’s own embedding');
    const em = (await admin(srv.url, '/api/v1/admin/embedding')).json.final;
    assert.equal(s.source.batch, em.batch);
    assert.equal(s.dimensions, Math.min(4, em.dims));
    for (const p of s.stimuli) p.x.forEach((v, c) => assert.ok(Math.abs(v - em.coordinates[p.id][c]) < 1e-9));
    const img = await getBytes(`${srv.url}/api/v1/space/image?x=${s.centre.join(',')}`);
    assert.equal(img.status, 200);
    assert.equal(img.headers.get('x-space-version'), s.version);
    // an editor opened before the switch names its version and keeps its space
    const old = await getBytes(`${srv.url}/api/v1/space/image?x=${first.centre.join(',')}&v=${encodeURIComponent(first.version)}`);
    assert.equal(old.status, 200);
    assert.equal(old.headers.get('x-space-version'), first.version);
    assert.notEqual(first.version, s.version);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('triad space strips | brdf | info, and their errors', async () => {
  const exp = spaceExperiment();
  try {
    const strips = join(exp.dir, 'strips.png');
    let r = await run(['space', 'strips', '--config', exp.config, '--steps', '4', '--gap', '2', '-o', strips]);
    assert.equal(r.code, 0, r.stderr);
    assert.deepEqual(pngSize(readFileSync(strips)), { sig: 'PNG', w: 4 * 24 + 3 * 2, h: 3 * 16 + 2 * 2, type: 0 });
    const out = join(exp.dir, 'x.binary');
    r = await run(['space', 'brdf', '--embedding', join(exp.dir, 'fit.json'), '--brdf-dir', join(exp.dir, 'brdf'), '--at', '0.1,0.2,0.3', '-o', out]);
    assert.equal(r.code, 0, r.stderr);
    assert.equal(readFileSync(out).length, 12 + 8 * 3 * 60);
    r = await run(['space', 'info', '--config', exp.config, '--dims', '2']);
    assert.equal(r.code, 0, r.stderr);
    assert.equal(JSON.parse(r.stdout.toString()).dimensions, 2);
    r = await run(['space', 'image', '--config', exp.config, '--at', '1,2', '-o', join(exp.dir, 'y.png')]);
    assert.equal(r.code, 2);
    assert.match(r.stderr, /exactly 3/);
    r = await run(['space', 'strips', '-o', join(exp.dir, 'z.png')]);
    assert.equal(r.code, 1);
    assert.match(r.stderr, /no embedding/);
    r = await run(['space', 'bogus']);
    assert.equal(r.code, 2);
  } finally {
    exp.cleanup();
  }
});
