// memory_bot.test.mjs: a scripted worker against a real server
// (tests/README.md). The memory bot answers at random but remembers: a trial
// whose image URLs, or whose image bytes, it has seen before gets its earlier
// answer again (the validation repeats), and in training two equal URLs or byte
// strings are the pair. It uses only the participant API and the image bytes.
//
// Control: with protocol.image_variants 0 (each stimulus always the same
// bytes) the bot passes training and every validation repeat, so the test can
// see it work. With per-trial URLs plus 4 variants it must pass nothing:
// 0 of 6 accepted, with training and without it.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { createHash } from 'node:crypto';
import { makeExperiment, startServer, admin, sleep } from './helpers.mjs';
import { json, PAIRS, rng } from './bot_helpers.mjs';

// Plays one session as the memory bot. Returns {outcome, bytes, images, repeatsRecognised}.
export async function memoryBot(base, worker, seed) {
  const random = rng(seed);
  const start = await json(base, 'POST', '/api/v1/sessions', { worker_id: worker });
  assert.equal(start.status, 201, JSON.stringify(start.json));
  const session = start.json.session;
  const byUrl = new Map(); // sorted URLs -> the two URLs chosen
  const byBytes = new Map(); // sorted byte hashes -> the two hashes chosen
  let bytes = 0, images = 0, recognised = 0;
  for (let step = 0; step < 1000; step++) {
    const t = await json(base, 'GET', `/api/v1/sessions/${session}/trial`);
    assert.equal(t.status, 200);
    if (t.json.state === 'done') return { outcome: t.json.outcome, bytes, images, recognised };
    const trial = t.json.trial;
    const urls = trial.images;
    const hashes = [];
    for (const u of urls) {
      const res = await fetch(base + '/' + u);
      assert.equal(res.status, 200, u);
      const buf = Buffer.from(await res.arrayBuffer());
      bytes += buf.length;
      images++;
      hashes.push(createHash('sha256').update(buf).digest('hex'));
    }
    let pair = null;
    const equal = (xs) => PAIRS.find(([p, q]) => xs[p] === xs[q]);
    if (trial.phase === 'training') {
      pair = equal(urls) || equal(hashes) || null;
    } else {
      for (const [keys, memory] of [[urls, byUrl], [hashes, byBytes]]) {
        const chosen = memory.get([...keys].sort().join(' '));
        if (chosen && !pair) {
          const p = chosen.map((k) => keys.indexOf(k)).sort();
          if (p[0] >= 0 && p[0] !== p[1]) pair = p;
        }
      }
      if (pair) recognised++;
    }
    pair = pair || PAIRS[Math.floor(random() * 3)];
    if (trial.phase !== 'training') {
      byUrl.set([...urls].sort().join(' '), pair.map((p) => urls[p]));
      byBytes.set([...hashes].sort().join(' '), pair.map((p) => hashes[p]));
    }
    await sleep(trial.enable_after_ms + 3);
    const a = await json(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: trial.id, pair, rt_ms: trial.enable_after_ms + 2 });
    assert.equal(a.status, 200, JSON.stringify(a.json));
  }
  throw new Error('session did not end');
}

async function runBots({ variants, training }) {
  const exp = makeExperiment({
    n: 10,
    protocol: {
      delay_ms: 5, training_trials: training, training_max_errors: 1, test_trials: 20, validation_trials: 10,
      validation_min_consistency: 0.8, image_variants: variants,
      // What the bytes and URLs betray, measured by the paper's consistency
      // rule: with bots only there is no honest crowd for the fair rule's
      // agreement test (image_bot.test.mjs has one).
      screening: 'paper',
    },
    sampling: { selector: 'random', batch_size: 120, responses_per_triplet: 10, max_iterations: 1, seed: 11 },
  });
  const srv = await startServer(exp.config);
  try {
    const results = [];
    for (let b = 0; b < 6; b++) results.push(await memoryBot(srv.url, `MEM${b}`, 1000 + b));
    const parts = await admin(srv.url, '/api/v1/admin/participants');
    const list = parts.json.participants;
    const consistency = list.map((p) => p.validation_consistency).filter((c) => typeof c === 'number');
    return { results, consistency, accepted: results.filter((r) => r.outcome === 'accepted').length };
  } finally {
    await srv.stop();
    exp.cleanup();
  }
}

test('control: with the files served as they are, the memory bot passes everything', async () => {
  const r = await runBots({ variants: 0, training: 4 });
  console.log(`memory bot, image_variants 0: ${r.accepted}/6 accepted, consistency ${JSON.stringify(r.consistency)}`);
  assert.equal(r.accepted, 6, JSON.stringify(r.results));
  assert.ok(r.consistency.every((c) => c === 1));
});

test('per-trial URLs plus 4 variants: 0 of 6 memory bots accepted (training and validation)', async () => {
  const r = await runBots({ variants: 4, training: 4 });
  console.log(`memory bot, image_variants 4, with training: ${r.accepted}/6 accepted, outcomes ${r.results.map((x) => x.outcome).join(',')}`);
  assert.equal(r.accepted, 0, JSON.stringify(r.results));
  assert.ok(r.results.every((x) => x.outcome === 'rejected_training'), 'training cannot be passed by matching');
  const v = await runBots({ variants: 4, training: 0 });
  const mean = v.consistency.reduce((a, b) => a + b, 0) / v.consistency.length;
  console.log(`memory bot, image_variants 4, no training: ${v.accepted}/6 accepted, mean consistency ${mean.toFixed(2)}, repeats recognised ${v.results.map((x) => x.recognised).join(',')}`);
  assert.equal(v.accepted, 0, JSON.stringify(v.results));
  assert.ok(v.results.every((x) => x.recognised === 0), 'no repeat is recognisable by URL or bytes');
  assert.ok(mean < 0.8);
});
