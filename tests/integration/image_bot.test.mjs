// image_bot.test.mjs: a bot that compares the pictures, against the fair
// screening rule (server/README.md "Screening"). The perceptual-hash bot
// decodes each PNG, shrinks it to 16x16 grey means and clusters the images
// it has seen by L1 distance, so the server's pixel variants do not hide a
// stimulus from it: it answers training right (the two copies of one
// image), recognises every validation repeat (the same three clusters get
// the same pair), and answers test trials at random. It uses only the
// participant API and the image bytes.
//
// An honest crowd (`triad simulate`, diligent) plays first. Under the
// paper's rule (consistency of the repeats only) the bots pass; under the
// fair rule their test answers agree with the crowd no better than chance
// and they are rejected, or accepted and flagged with screening_action flag.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { inflateSync } from 'node:zlib';
import { makeExperiment, startServer, admin, simulate, sleep } from './helpers.mjs';
import { json, PAIRS, rng } from './bot_helpers.mjs';

// Decodes an 8-bit, non-interlaced grey, RGB or RGBA PNG to grey values.
export function decodeGrey(buf) {
  let w = 0, h = 0, type = 0;
  const idat = [];
  for (let off = 8; off < buf.length;) {
    const len = buf.readUInt32BE(off), kind = buf.toString('latin1', off + 4, off + 8);
    const data = buf.subarray(off + 8, off + 8 + len);
    if (kind === 'IHDR') {
      w = data.readUInt32BE(0); h = data.readUInt32BE(4); type = data[9];
      assert.equal(data[8], 8, 'bit depth 8');
      assert.equal(data[12], 0, 'not interlaced');
    } else if (kind === 'IDAT') idat.push(data);
    off += 12 + len;
  }
  const ch = { 0: 1, 2: 3, 4: 2, 6: 4 }[type];
  assert.ok(ch, `colour type ${type}`);
  const raw = inflateSync(Buffer.concat(idat)), stride = w * ch;
  const px = Buffer.alloc(h * stride);
  for (let y = 0; y < h; y++) {
    const f = raw[y * (stride + 1)], src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    for (let x = 0; x < stride; x++) {
      const a = x >= ch ? px[y * stride + x - ch] : 0, b = y ? px[(y - 1) * stride + x] : 0;
      const c = x >= ch && y ? px[(y - 1) * stride + x - ch] : 0;
      const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
      const pred = [0, a, b, (a + b) >> 1, pa <= pb && pa <= pc ? a : pb <= pc ? b : c][f];
      px[y * stride + x] = (src[x] + pred) & 255;
    }
  }
  const grey = new Float64Array(w * h);
  for (let i = 0; i < w * h; i++) {
    const colour = Math.min(ch, 3);
    let s = 0;
    for (let k = 0; k < colour; k++) s += px[i * ch + k];
    grey[i] = s / colour;
  }
  return { w, h, grey };
}

// 16x16 grey means of an image.
export function phash(buf) {
  const { w, h, grey } = decodeGrey(buf);
  const out = new Float64Array(256), n = new Float64Array(256);
  for (let y = 0; y < h; y++)
    for (let x = 0; x < w; x++) {
      const k = Math.floor((y * 16) / h) * 16 + Math.floor((x * 16) / w);
      out[k] += grey[y * w + x];
      n[k]++;
    }
  return out.map((v, k) => v / Math.max(1, n[k]));
}

// Plays one session as the perceptual-hash bot: {outcome, trainingErrors, recognised}.
export async function imageBot(base, worker, seed) {
  const random = rng(seed);
  const start = await json(base, 'POST', '/api/v1/sessions', { worker_id: worker });
  assert.equal(start.status, 201, JSON.stringify(start.json));
  const session = start.json.session;
  const clusters = []; // one hash per stimulus seen
  const cluster = (hash) => { // nearest within 2 grey levels per cell, else a new one
    for (let c = 0; c < clusters.length; c++) {
      let d = 0;
      for (let k = 0; k < 256; k++) d += Math.abs(clusters[c][k] - hash[k]);
      if (d / 256 < 2) return c;
    }
    clusters.push(hash);
    return clusters.length - 1;
  };
  const memory = new Map(); // sorted clusters -> the two chosen
  let recognised = 0, trainingErrors = 0;
  for (let step = 0; step < 1000; step++) {
    const t = await json(base, 'GET', `/api/v1/sessions/${session}/trial`);
    assert.equal(t.status, 200);
    if (t.json.state === 'done') return { outcome: t.json.outcome, trainingErrors, recognised };
    const trial = t.json.trial;
    const ids = [];
    for (const u of trial.images) {
      const res = await fetch(base + '/' + u);
      assert.equal(res.status, 200, u);
      ids.push(cluster(phash(Buffer.from(await res.arrayBuffer()))));
    }
    let pair = PAIRS.find(([p, q]) => ids[p] === ids[q]); // training: two copies of one image
    const key = [...ids].sort().join(' ');
    if (!pair && memory.has(key)) {
      const [u, v] = memory.get(key);
      pair = PAIRS.find(([p, q]) => (ids[p] === u && ids[q] === v) || (ids[p] === v && ids[q] === u));
      if (pair) recognised++;
    }
    pair = pair || PAIRS[Math.floor(random() * 3)];
    if (trial.phase !== 'training') memory.set(key, [ids[pair[0]], ids[pair[1]]]);
    await sleep(trial.enable_after_ms + 2);
    const a = await json(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: trial.id, pair, rt_ms: trial.enable_after_ms + 1 });
    assert.equal(a.status, 200, JSON.stringify(a.json));
    if (trial.phase === 'training' && a.json.correct === false) trainingErrors++;
  }
  throw new Error('session did not end');
}

// An honest crowd of 12, then 6 bots; returns the bots' results and rows.
async function crowdThenBots(protocol) {
  const exp = makeExperiment({
    n: 12,
    protocol: {
      delay_ms: 5, training_trials: 4, training_max_errors: 0, test_trials: 40, validation_trials: 10,
      image_variants: 4, ...protocol,
    },
    sampling: { selector: 'random', batch_size: 60, responses_per_triplet: 30, max_iterations: 1, seed: 5 },
  });
  const srv = await startServer(exp.config);
  try {
    const sim = await simulate(srv.url, ['--workers', '12', '--type', 'diligent', '--noise', '0.05',
      '--concurrency', '3', '--seed', '4', '--prefix', 'H', '--quiet']);
    assert.equal(sim.out.errors, 0, sim.stderr);
    const bots = [];
    for (let b = 0; b < 6; b++) bots.push(await imageBot(srv.url, `BOT${b}`, 100 + b));
    const rows = (await admin(srv.url, '/api/v1/admin/participants')).json.participants;
    const csv = (await admin(srv.url, '/api/v1/admin/export/participants.csv')).text;
    assert.match(csv.split('\n')[0], /,screening_rule,decided_by,statistic,threshold,flagged/);
    return { sim: sim.out, bots, rows };
  } finally {
    await srv.stop();
    exp.cleanup();
  }
}

test('perceptual-hash bots pass training and every repeat, and the paper rule accepts them', async () => {
  const r = await crowdThenBots({ screening: 'paper' });
  console.log(`paper rule: honest ${r.sim.types.diligent.accepted}/12 accepted, bots ${r.bots.map((b) => `${b.outcome}:${b.recognised}`).join(' ')}`);
  assert.ok(r.bots.every((b) => b.trainingErrors === 0 && b.recognised === 10), JSON.stringify(r.bots));
  assert.ok(r.bots.every((b) => b.outcome === 'accepted'), JSON.stringify(r.bots));
});

test('the fair rule rejects them: their answers agree with the crowd no better than chance', async () => {
  const r = await crowdThenBots({});
  const bots = r.rows.filter((p) => p.worker_id.startsWith('BOT'));
  console.log(`fair rule: honest ${r.sim.types.diligent.accepted}/12 accepted, bots ${bots.map((p) => `${p.outcome}:${p.decided_by}:${p.statistic.toFixed(2)}`).join(' ')}`);
  assert.equal(r.sim.types.diligent.accepted, 12, JSON.stringify(r.sim));
  assert.ok(r.bots.every((b) => b.trainingErrors === 0 && b.recognised === 10), JSON.stringify(r.bots));
  assert.equal(bots.length, 6);
  // A bot that answers at random passes the agreement test with probability
  // about 0.1% (its null): one of six passing happens in about 1 run of 170
  // (seen once in the ASan build, z 3.31), two in about 1 of 70,000.
  const passed = bots.filter((p) => p.outcome === 'accepted');
  assert.ok(passed.length <= 1, JSON.stringify(passed));
  for (const p of passed)
    assert.ok(p.decided_by === 'agreement' && p.statistic >= p.threshold, JSON.stringify(p));
  for (const p of bots.filter((x) => x.outcome !== 'accepted')) {
    assert.equal(p.outcome, 'rejected_validation', JSON.stringify(p));
    assert.equal(p.screening_rule, 'fair');
    assert.equal(p.decided_by, 'agreement');
    assert.ok(p.statistic < p.threshold, JSON.stringify(p));
    assert.match(p.reason, /no better than chance/);
  }
  // The honest: accepted; the first of them may be untested (too few other
  // answers yet for the test to have its power), the others pass it.
  const honest = r.rows.filter((x) => x.worker_id.startsWith('H'));
  assert.ok(honest.every((p) => p.outcome === 'accepted'), JSON.stringify(honest));
  assert.ok(honest.filter((p) => p.decided_by === 'agreement').length >= 6, JSON.stringify(honest));
});

test('with screening_action flag they are accepted and flagged for the researcher', async () => {
  const r = await crowdThenBots({ screening_action: 'flag' });
  const bots = r.rows.filter((p) => p.worker_id.startsWith('BOT'));
  // All accepted; all but (about once in 170 runs) one flagged, as above.
  assert.ok(bots.length === 6 && bots.every((p) => p.outcome === 'accepted'), JSON.stringify(bots));
  const flagged = bots.filter((p) => p.flagged === true);
  assert.ok(flagged.length >= 5, JSON.stringify(bots));
  assert.ok(flagged.every((p) => /^flagged and accepted/.test(p.reason)));
  assert.ok(r.rows.filter((x) => x.worker_id.startsWith('H')).every((p) => p.flagged === false));
});
