// field.test.mjs: real participants only (server/README.md) against a real
// server: opaque per-trial image URLs and their variants; the admin-side trial
// truth; the entry key; session starts per client address, behind a trusted
// proxy or not; the admin lock-out and its bounded log; rt_ms checks and
// server_rt_ms; and `triad reconcile` with MTurk and Prolific files and the
// confirmed-only export.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { createHash } from 'node:crypto';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import {
  makeExperiment, startServer, api, admin, playSession, startSession, sleep, trainingPair, parseCsv, BIN, TOKEN,
} from './helpers.mjs';

const sha = (buf) => createHash('sha256').update(buf).digest('hex');

async function withServer(opts, fn) {
  const exp = makeExperiment(opts);
  const srv = await startServer(exp.config);
  try {
    return await fn(srv.url, srv, exp);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
}

test('image URLs are per trial and position, name no stimulus, and training copies differ in bytes', async () => {
  await withServer({}, async (base) => {
    const session = await startSession(base, 'IMG1');
    const t = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
    assert.equal(t.phase, 'training');
    for (let p = 0; p < 3; p++) {
      assert.equal(t.images[p], `api/v1/sessions/${session}/trials/${t.id}/images/${p}`);
      assert.ok(!/s\d|png/.test(t.images[p].replace(session, '').replace(t.id, '')), t.images[p]);
    }
    const bodies = [];
    for (const u of t.images) {
      const r = await fetch(`${base}/${u}`);
      assert.equal(r.status, 200);
      assert.equal(r.headers.get('content-type'), 'image/png');
      assert.match(r.headers.get('cache-control'), /private/);
      bodies.push(Buffer.from(await r.arrayBuffer()));
    }
    assert.equal(new Set(bodies.map((b) => b.length)).size, 1, 'one size for every image (protocol.image_padding)');
    const [p, q] = trainingPair(t); // the truth says which two are the same stimulus
    assert.notEqual(sha(bodies[p]), sha(bodies[q]), 'the two copies are different bytes');
    const again = Buffer.from(await (await fetch(`${base}/${t.images[p]}`)).arrayBuffer());
    assert.equal(sha(again), sha(bodies[p]), 'a re-fetch gets the same bytes');
    const head = await fetch(`${base}/${t.images[0]}`, { method: 'HEAD' });
    assert.equal(head.status, 200);
    // Not served, not this session's, no such position: 404.
    assert.equal((await api(base, 'GET', `/api/v1/sessions/${session}/trials/0123456789abcdef/images/0`)).json.error.code, 'unknown_trial');
    const other = await startSession(base, 'IMG2');
    assert.equal((await api(base, 'GET', `/api/v1/sessions/${other}/trials/${t.id}/images/0`)).json.error.code, 'unknown_trial');
    assert.equal((await api(base, 'GET', `/api/v1/sessions/${session}/trials/${t.id}/images/3`)).status, 404);
    assert.equal((await api(base, 'GET', `/api/v1/sessions/${'0'.repeat(48)}/trials/${t.id}/images/0`)).json.error.code, 'unknown_session');
    // The truth is admin-only.
    assert.equal((await api(base, 'GET', `/api/v1/admin/sessions/${session}/trials/${t.id}`)).status, 401);
    const truth = await admin(base, `/api/v1/admin/sessions/${session}/trials/${t.id}`);
    assert.equal(truth.json.kind, 'training');
    assert.deepEqual(truth.json.stimuli, t.stimuli);
  });
});

test('a validation repeat has new URLs and new bytes for every image', async () => {
  await withServer({ protocol: { training_trials: 0, test_trials: 4, validation_trials: 3 } }, async (base) => {
    const r = await playSession(base, 'VAL1');
    assert.equal(r.outcome, 'accepted');
    const hashes = new Map();
    for (const t of r.trials) {
      const hs = [];
      for (const u of t.images) hs.push(sha(Buffer.from(await (await fetch(`${base}/${u}`)).arrayBuffer())));
      hashes.set(t.id, hs);
    }
    let repeats = 0;
    for (const t of r.trials) {
      const truth = await admin(base, `/api/v1/admin/sessions/${r.session}/trials/${t.id}`);
      if (truth.json.kind !== 'validation') continue;
      repeats++;
      const orig = r.trials.find((x) => x.id === truth.json.repeat_of);
      assert.ok(orig, 'the original is an earlier trial of the session');
      assert.deepEqual([...orig.stimuli].sort(), [...t.stimuli].sort());
      for (const h of hashes.get(t.id)) assert.ok(!hashes.get(orig.id).includes(h), 'no image bytes in common with the original');
      for (const u of t.images) assert.ok(!orig.images.includes(u));
    }
    assert.equal(repeats, 3);
  });
});

test('the entry key: missing or wrong is 403 entry_key, right starts the session', async () => {
  await withServer({ extra: { access: { entry_key: 'k3y-Study.1' } } }, async (base) => {
    const no = await api(base, 'POST', '/api/v1/sessions', { worker_id: 'EK1' });
    assert.equal(no.status, 403);
    assert.equal(no.json.error.code, 'entry_key');
    const wrong = await api(base, 'POST', '/api/v1/sessions', { worker_id: 'EK1', entry_key: 'k3y-Study.2' });
    assert.equal(wrong.status, 403);
    assert.equal((await api(base, 'POST', '/api/v1/sessions', { worker_id: 'EK1', entry_key: 'k3y-Study.1' })).status, 201);
  });
});

test('session starts per address: refused with 429 and Retry-After; resumes and refusals do not count', async () => {
  await withServer({ extra: { access: { session_starts_per_ip: 2, session_start_window_s: 600 } } }, async (base) => {
    const body = (w) => ({ worker_id: w, assignment_id: 'A-' + w });
    assert.equal((await api(base, 'POST', '/api/v1/sessions', body('RL1'))).status, 201);
    assert.equal((await api(base, 'POST', '/api/v1/sessions', body('RL1'))).status, 200); // resumed
    assert.equal((await api(base, 'POST', '/api/v1/sessions', { worker_id: 'a b' })).status, 400);
    assert.equal((await api(base, 'POST', '/api/v1/sessions', body('RL2'))).status, 201);
    const third = await api(base, 'POST', '/api/v1/sessions', body('RL3'));
    assert.equal(third.status, 429);
    assert.equal(third.json.error.code, 'rate_limited');
    assert.ok(Number(third.headers.get('retry-after')) > 0);
    // Without a trusted proxy, X-Forwarded-For changes nothing.
    const forged = await api(base, 'POST', '/api/v1/sessions', body('RL4'), { 'X-Forwarded-For': '198.51.100.7' });
    assert.equal(forged.status, 429);
  });
});

test('behind a trusted proxy each forwarded client has its own budget', async () => {
  const opts = { extra: { listen: { address: '127.0.0.1', port: 0, trusted_proxies: '127.0.0.1' },
    access: { session_starts_per_ip: 1 } } };
  await withServer(opts, async (base) => {
    const start = (w, xff) => api(base, 'POST', '/api/v1/sessions', { worker_id: w }, xff ? { 'X-Forwarded-For': xff } : {});
    assert.equal((await start('TP1', '198.51.100.1')).status, 201);
    assert.equal((await start('TP2', '198.51.100.1')).status, 429);
    assert.equal((await start('TP3', '203.0.113.5, 198.51.100.2')).status, 201); // the rightmost untrusted hop
    assert.equal((await start('TP4', '198.51.100.1, 198.51.100.2')).status, 429); // a client cannot prepend its way out
    assert.equal((await start('TP5', '2001:db8:1:2::1')).status, 201);
    assert.equal((await start('TP6', '2001:db8:1:2::99')).status, 429); // same /64
    assert.equal((await start('TP7')).status, 201); // the proxy itself
  });
});

test('failed admin logins lock the address out, never the right token, and are logged boundedly', async () => {
  await withServer({ extra: { access: { admin_failures_per_ip: 3, admin_failure_window_s: 600 } } }, async (base, srv) => {
    assert.equal((await admin(base, '/api/v1/admin/status')).status, 200);
    for (let i = 0; i < 3; i++) assert.equal((await api(base, 'GET', '/api/v1/admin/status', undefined, { Authorization: 'Bearer wrong' + i })).status, 401);
    for (let i = 0; i < 20; i++) {
      const locked = await api(base, 'GET', '/api/v1/admin/status', undefined, { Authorization: 'Bearer wrong' });
      assert.equal(locked.status, 429);
      assert.equal(locked.json.error.code, 'rate_limited');
      assert.ok(Number(locked.headers.get('retry-after')) > 0);
    }
    // The researcher, from the same address (e.g. behind the same proxy), still gets in.
    assert.equal((await admin(base, '/api/v1/admin/status')).status, 200);
    assert.equal((await api(base, 'GET', '/api/v1/admin/status')).status, 429); // no token: a failure
    await sleep(100);
    const lines = srv.stderr().split('\n').filter((l) => /admin auth/.test(l));
    assert.equal(lines.length, 2, lines.join('\n')); // the first failure and the lock-out
  });
});

test('X-Forwarded-For from a peer that is not a trusted proxy: ignored, and serve says so once', async () => {
  await withServer({ extra: { access: { session_starts_per_ip: 1 } } }, async (base, srv) => {
    const start = (w, xff) => api(base, 'POST', '/api/v1/sessions', { worker_id: w }, { 'X-Forwarded-For': xff });
    assert.equal((await start('XF1', '198.51.100.1')).status, 201);
    assert.equal((await start('XF2', '198.51.100.2')).status, 429); // both are the peer
    await sleep(100);
    const lines = srv.stderr().split('\n').filter((l) => /X-Forwarded-For/.test(l));
    assert.equal(lines.length, 1, srv.stderr());
    assert.match(lines[0], /127\.0\.0\.1 is not in listen\.trusted_proxies/);
  });
  await withServer({ extra: { listen: { address: '127.0.0.1', port: 0, trusted_proxies: '127.0.0.1' } } }, async (base, srv) => {
    assert.equal((await api(base, 'POST', '/api/v1/sessions', { worker_id: 'XF3' }, { 'X-Forwarded-For': '198.51.100.3' })).status, 201);
    await sleep(100);
    assert.doesNotMatch(srv.stderr(), /X-Forwarded-For/);
  });
});

test('rt_ms: 0 and longer than the server measured are refused; server_rt_ms is exported', async () => {
  await withServer({}, async (base) => {
    const session = await startSession(base, 'RT1');
    const t = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
    await sleep(40);
    const zero = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: trainingPair(t), rt_ms: 0 });
    assert.equal(zero.status, 400);
    const long = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: trainingPair(t), rt_ms: 60000 });
    assert.equal(long.status, 400);
    assert.match(long.json.error.message, /longer than the \d+ ms since the trial was served/);
    assert.equal((await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: trainingPair(t), rt_ms: 30 })).status, 200);
    const csv = await admin(base, '/api/v1/admin/export/responses.csv');
    const row = parseCsv(csv.text).find((x) => x.trial_id === t.id);
    assert.equal(row.rt_ms, '30');
    assert.ok(Number(row.server_rt_ms) >= 40, row.server_rt_ms);
  });
});

function reconcile(config, file) {
  return new Promise((resolve) => {
    execFile(BIN, ['reconcile', config, file], (err, stdout, stderr) => resolve({ code: err ? err.code : 0, stdout, stderr }));
  });
}

test('triad reconcile: MTurk and Prolific records confirm sessions; the confirmed export keeps only them', async () => {
  await withServer({ sampling: { responses_per_triplet: 5 } }, async (base, srv, exp) => {
    const mk = async (w, a, code) => {
      const s = await api(base, 'POST', '/api/v1/sessions', { worker_id: w, assignment_id: a });
      assert.equal(s.status, 201);
      return s.json.session;
    };
    // Four MTurk sessions and two Prolific ones, played to acceptance.
    const sessions = {};
    for (const [w, a] of [['W1', 'A1'], ['W2', 'A2'], ['W3', 'A3'], ['W4', 'A4'], ['P1', 'S1'], ['P2', 'S2']]) sessions[w] = await mk(w, a);
    const codes = {};
    for (const [w, s] of Object.entries(sessions)) {
      for (;;) {
        const t = await api(base, 'GET', `/api/v1/sessions/${s}/trial`);
        if (t.json.state === 'done') { codes[w] = t.json.completion_code; assert.equal(t.json.outcome, 'accepted'); break; }
        const tr = t.json.trial;
        const ids = tr.stimuli.map((x) => Number(x.slice(1)));
        const pair = tr.phase === 'training' ? trainingPair(tr) : [0, 1, 2].sort((a, b) => ids[a] - ids[b]).slice(0, 2).sort();
        await sleep(30);
        assert.equal((await api(base, 'POST', `/api/v1/sessions/${s}/answer`, { trial_id: tr.id, pair, rt_ms: 25 })).status, 200);
      }
    }
    const mturk = join(exp.dir, 'Batch_123_batch_results.csv');
    writeFileSync(mturk, [
      '"HITId","AssignmentId","WorkerId","AssignmentStatus","Answer.completion_code","Answer.outcome"',
      `"H","A1","W1","Approved","${codes.W1}","accepted"`,
      `"H","A2","W2","Rejected","${codes.W2}","accepted"`,
      `"H","A3","W3","Submitted","WRONGCODE","accepted"`,
      '"H","A9","W9","Submitted","X","accepted"',
    ].join('\r\n') + '\r\n');
    const m = await reconcile(exp.config, mturk);
    assert.equal(m.code, 0, m.stderr);
    const ms = JSON.parse(m.stdout);
    assert.equal(ms.platform, 'mturk');
    assert.equal(ms.confirmed, 1);
    assert.equal(ms.unmatched, 5);
    assert.equal(ms.reasons['platform status Rejected'], 1);
    assert.equal(ms.reasons['completion code differs'], 1);
    assert.equal(ms.reasons['no platform record'], 3);
    assert.equal(ms.records_without_session, 1);
    assert.deepEqual(ms.examples, ['W9']);
    const prolific = join(exp.dir, 'prolific_export.csv');
    writeFileSync(prolific, '\ufeffSubmission id,Participant id,Status,Started at,Completion code\n' +
      `S1,P1,AWAITING REVIEW,2026-12-15,${codes.P1}\nS2,P2,RETURNED,2026-12-15,\n`);
    const p = await reconcile(exp.config, prolific);
    assert.equal(p.code, 0, p.stderr);
    const ps = JSON.parse(p.stdout);
    assert.equal(ps.platform, 'prolific');
    assert.equal(ps.confirmed, 2); // W1 (kept from the MTurk file) and P1
    const confirmed = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv?confirmed=1')).text);
    assert.deepEqual([...new Set(confirmed.map((x) => x.worker_id))].sort(), ['P1', 'W1']);
    assert.ok(confirmed.every((x) => x.kind === 'test' && x.outcome === 'accepted'));
    const cleaned = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv?cleaned=1')).text);
    assert.equal(new Set(cleaned.map((x) => x.worker_id)).size, 6);
    assert.equal((await admin(base, '/api/v1/admin/export/responses.csv?confirmed=maybe')).status, 400);
    // Bad files are refused clearly and change nothing.
    const bad = join(exp.dir, 'bad.csv');
    writeFileSync(bad, 'a,b,c\n1,2,3\n');
    const b = await reconcile(exp.config, bad);
    assert.equal(b.code, 1);
    assert.match(b.stderr, /not an MTurk batch results CSV/);
    writeFileSync(bad, '"WorkerId","AssignmentId"\n"W1","A1"\n');
    assert.match((await reconcile(exp.config, bad)).stderr, /no column 'AssignmentStatus'/);
    const again = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv?confirmed=1')).text);
    assert.equal(again.length, confirmed.length);
  });
});
