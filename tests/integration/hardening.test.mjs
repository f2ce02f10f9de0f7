// hardening.test.mjs: bad input of every kind over HTTP: malformed JSON, wrong
// types, wrong content types, huge bodies, forged session tokens, admin auth,
// path tricks against the static folder, wrong methods, broken config files.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import http from 'node:http';
import { symlinkSync, writeFileSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { makeExperiment, startServer, runFailing, api, admin, startSession, sleep, TOKEN, trainingPair } from './helpers.mjs';

let exp, srv, base;
before(async () => {
  exp = makeExperiment();
  writeFileSync(join(exp.dir, 'secret.txt'), 'do not serve\n');
  symlinkSync(join(exp.dir, 'secret.txt'), join(exp.dir, 'static', 'leak.txt'));
  symlinkSync(join(exp.dir, 'static', 'app.js'), join(exp.dir, 'static', 'inside.js'));
  srv = await startServer(exp.config);
  base = srv.url;
});
after(async () => { await srv.stop(); exp.cleanup(); });

function assertError(r, status, code) {
  assert.equal(r.status, status, r.text);
  assert.equal(typeof r.json?.error?.message, 'string', r.text);
  assert.equal(r.json.error.code, code, r.text);
  assert.match(r.headers.get('content-type'), /^application\/json/);
}

// A request with the path sent exactly as given (fetch would normalize it).
function raw(method, path, { headers = {}, body } = {}) {
  const u = new URL(base);
  return new Promise((resolve, reject) => {
    const req = http.request({ host: u.hostname, port: u.port, method, path, headers }, (res) => {
      let data = '';
      res.on('data', (d) => { data += d; });
      res.on('end', () => resolve({ status: res.statusCode, headers: res.headers, text: data }));
    });
    req.on('error', reject);
    if (body) req.write(body);
    req.end();
  });
}

test('malformed JSON, non-objects and empty bodies are 400 bad_json', async () => {
  assertError(await api(base, 'POST', '/api/v1/sessions', '{"worker_id": "W",'), 400, 'bad_json');
  assertError(await api(base, 'POST', '/api/v1/sessions', '["W"]'), 400, 'bad_json');
  assertError(await api(base, 'POST', '/api/v1/sessions', ''), 400, 'bad_json');
  assertError(await api(base, 'POST', '/api/v1/sessions', '{"worker_id": "A", "worker_id": "B"}'), 400, 'bad_json');
  const r = await api(base, 'POST', '/api/v1/sessions', '{"worker_id": "W",');
  assert.match(r.json.error.message, /line 1/);
});

test('wrong types and values are 400 bad_request naming the field', async () => {
  assertError(await api(base, 'POST', '/api/v1/sessions', {}), 400, 'bad_request');
  for (const body of [{ worker_id: 7 }, { worker_id: ['W'] }, { worker_id: 'W', hit_id: 3 }]) {
    const r = await api(base, 'POST', '/api/v1/sessions', body);
    assertError(r, 400, 'bad_request');
    assert.match(r.json.error.message, /worker_id|hit_id/);
  }
  assertError(await api(base, 'POST', '/api/v1/sessions', { worker_id: 'a b' }), 400, 'bad_request');
  assertError(await api(base, 'POST', '/api/v1/sessions', { worker_id: 'x'.repeat(129) }), 400, 'bad_request');
  assertError(await api(base, 'POST', '/api/v1/sessions', { worker_id: '<script>' }), 400, 'bad_request');
  assertError(await api(base, 'POST', '/api/v1/sessions', { worker_id: 'W9', turk_submit_to: 'javascript:alert(1)' }), 400, 'bad_request');
  const session = await startSession(base, 'TYPES1');
  const t = (await api(base, 'GET', `/api/v1/sessions/${session}/trial`)).json.trial;
  await sleep(35);
  const bad = [
    { pair: [0, 1], rt_ms: 1 },
    { trial_id: 5, pair: [0, 1], rt_ms: 1 },
    { trial_id: t.id, pair: ['0', '1'], rt_ms: 1 },
    { trial_id: t.id, pair: [1, 1], rt_ms: 1 },
    { trial_id: t.id, pair: [0, 3], rt_ms: 1 },
    { trial_id: t.id, pair: [-1, 0], rt_ms: 1 },
    { trial_id: t.id, pair: [0, 1, 2], rt_ms: 1 },
    { trial_id: t.id, pair: [0.5, 1], rt_ms: 1 },
    { trial_id: t.id, pair: [0, 1] },
    { trial_id: t.id, pair: [0, 1], rt_ms: -5 },
    { trial_id: t.id, pair: [0, 1], rt_ms: '12' },
  ];
  for (const body of bad) assertError(await api(base, 'POST', `/api/v1/sessions/${session}/answer`, body), 400, 'bad_request');
  // None of that was stored: the trial still takes its answer.
  const ok = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: t.id, pair: trainingPair(t), rt_ms: 812.6 });
  assert.equal(ok.status, 200);
  assert.equal(ok.json.correct, true);
});

test('a non-JSON content type is 415', async () => {
  const r = await api(base, 'POST', '/api/v1/sessions', '{"worker_id": "CT1"}', { 'Content-Type': 'text/plain' });
  assertError(r, 415, 'unsupported_media_type');
  const f = await api(base, 'POST', '/api/v1/sessions', 'worker_id=CT1', { 'Content-Type': 'application/x-www-form-urlencoded' });
  assertError(f, 415, 'unsupported_media_type');
  // With charset it is fine.
  const ok = await api(base, 'POST', '/api/v1/sessions', '{"worker_id": "CT1"}', { 'Content-Type': 'application/json; charset=utf-8' });
  assert.equal(ok.status, 201);
});

test('huge bodies are 413, declared or chunked, and the server keeps working', async () => {
  const big = JSON.stringify({ worker_id: 'BIG', pad: 'x'.repeat(100000) });
  const r = await raw('POST', '/api/v1/sessions', { headers: { 'Content-Type': 'application/json', 'Content-Length': Buffer.byteLength(big) }, body: big });
  assert.equal(r.status, 413);
  assert.equal(JSON.parse(r.text).error.code, 'payload_too_large');
  const chunked = await raw('POST', '/api/v1/sessions', { headers: { 'Content-Type': 'application/json', 'Transfer-Encoding': 'chunked' }, body: big });
  assert.equal(chunked.status, 413);
  const ps = (await admin(base, '/api/v1/admin/participants')).json.participants;
  assert.equal(ps.filter((p) => p.worker_id === 'BIG').length, 0);
  assert.equal((await api(base, 'GET', '/api/v1/health')).status, 200);
});

test('forged or malformed session tokens are 404 unknown_session', async () => {
  const real = await startSession(base, 'TOKEN1');
  assert.match(real, /^[0-9a-f]{48}$/);
  const forged = [
    '0'.repeat(48), real.slice(0, -1) + (real.endsWith('0') ? '1' : '0'), real.toUpperCase(),
    '1', "' OR 1=1 --", 'x'.repeat(150), real + '0',
  ];
  for (const tok of forged) {
    assertError(await api(base, 'GET', `/api/v1/sessions/${encodeURIComponent(tok)}/trial`), 404, 'unknown_session');
    assertError(await api(base, 'POST', `/api/v1/sessions/${encodeURIComponent(tok)}/answer`, { trial_id: 'a', pair: [0, 1], rt_ms: 1 }), 404, 'unknown_session');
  }
  // Tokens are not sequential: two sessions share no long prefix.
  const other = await startSession(base, 'TOKEN2');
  assert.notEqual(other.slice(0, 8), real.slice(0, 8));
});

test('admin endpoints need the Bearer token; failures are logged without it', async () => {
  for (const path of ['/api/v1/admin/status', '/api/v1/admin/participants', '/api/v1/admin/export/responses.csv?cleaned=1']) {
    const none = await api(base, 'GET', path);
    assertError(none, 401, 'unauthorized');
    assert.equal(none.headers.get('www-authenticate'), 'Bearer');
    for (const h of ['Bearer wrong-token-guess-123', `Bearer ${TOKEN}x`, `Bearer ${TOKEN.slice(0, -1)}`, `Basic ${TOKEN}`, TOKEN, 'Bearer ']) {
      assertError(await api(base, 'GET', path, undefined, { Authorization: h }), 401, 'unauthorized');
    }
    assert.equal((await api(base, 'GET', path, undefined, { Authorization: `bearer ${TOKEN}` })).status, 200);
  }
  await sleep(50);
  assert.match(srv.stderr(), /admin auth failed: GET \/api\/v1\/admin\/status from 127\.0\.0\.1/);
  assert.ok(!srv.stderr().includes('wrong-token-guess-123'), 'the attempted token is not logged');
  assert.ok(!srv.stderr().includes(TOKEN), 'the real token is not logged');
  assertError(await admin(base, '/api/v1/admin/export/responses.csv?cleaned=maybe'), 400, 'bad_request');
});

test('static files have their MIME types; no path escapes the folder', async () => {
  const cases = [['/', 'text/html'], ['/index.html', 'text/html'], ['/app.js', 'text/javascript'],
    ['/style.css', 'text/css'], ['/img/s0.png', 'image/png'], ['/inside.js', 'text/javascript']];
  for (const [path, type] of cases) {
    const r = await raw('GET', path);
    assert.equal(r.status, 200, path);
    assert.ok(r.headers['content-type'].startsWith(type), `${path}: ${r.headers['content-type']}`);
    assert.equal(r.headers['x-content-type-options'], 'nosniff');
  }
  const head = await raw('HEAD', '/img/s1.png');
  assert.equal(head.status, 200);
  assert.equal(head.text, '');
  const secret = readFileSync(join(exp.dir, 'secret.txt'), 'utf8');
  const tricks = ['/../secret.txt', '/../../etc/passwd', '/%2e%2e/secret.txt', '/img/..%2f..%2fsecret.txt',
    '/img/%2e%2e/%2e%2e/config.json', '/..%5csecret.txt', '/leak.txt', '/.hidden', '/img/.', '//etc/passwd',
    '/img/s0.png%00.html', '/../config.json', '/img/../../config.json', '/nonexistent.html', '/img/'];
  for (const path of tricks) {
    const r = await raw('GET', path);
    assert.equal(r.status, 404, `${path} -> ${r.status} ${r.text.slice(0, 80)}`);
    assert.ok(!r.text.includes('do not serve') && !r.text.includes(secret) && !r.text.includes('root:'), path);
    assert.equal(JSON.parse(r.text).error.code, 'not_found');
  }
});

test('unknown paths are 404 and wrong methods 405, both as JSON errors', async () => {
  assertError(await api(base, 'GET', '/api/v1/nothing'), 404, 'not_found');
  assertError(await api(base, 'GET', '/api'), 404, 'not_found');
  const r = await api(base, 'GET', '/api/v1/sessions');
  assertError(r, 405, 'method_not_allowed');
  assert.equal(r.headers.get('allow'), 'POST');
  assertError(await api(base, 'DELETE', '/api/v1/health'), 405, 'method_not_allowed');
  assertError(await api(base, 'POST', '/index.html', {}), 405, 'method_not_allowed');
  const h = await api(base, 'GET', '/api/v1/health');
  assert.equal(h.status, 200);
  assert.equal(h.json.status, 'ok');
  assert.equal(h.headers.get('cache-control'), 'no-store');
});

test('broken configs and environments refuse to start, naming the file and the key', async () => {
  const e = makeExperiment();
  try {
    const cfg = JSON.parse(readFileSync(e.config, 'utf8'));
    const write = (obj, text) => writeFileSync(e.config, text ?? JSON.stringify(obj));
    const cases = [
      [null, '{"name": "x",', /config\.json:1:\d+: /],
      [{ ...cfg, colour: 'red' }, null, /config\.json: colour: unknown key/],
      [{ ...cfg, protocol: { ...cfg.protocol, delay_ms: 'slow' } }, null, /config\.json: protocol\.delay_ms: must be an integer/],
      [{ ...cfg, stimuli: cfg.stimuli.map((s, i) => (i === 2 ? { ...s, image: 'img/missing.png' } : s)) }, null, /config\.json: stimuli\[2\]\.image: no such file/],
      [{ ...cfg, listen: { address: 'localhost-ish', port: 0 } }, null, /config\.json: listen\.address/],
      [{ ...cfg, sampling: { ...cfg.sampling, selector: 'genius' } }, null, /config\.json: sampling\.selector/],
    ];
    for (const [obj, text, re] of cases) {
      write(obj, text);
      const r = await runFailing(e.config);
      assert.equal(r.code, 1, r.stderr);
      assert.match(r.stderr, re);
    }
    write(cfg);
    const noToken = await runFailing(e.config, { env: { TRIAD_TEST_TOKEN: '' } });
    assert.equal(noToken.code, 1);
    assert.match(noToken.stderr, /admin_token_env: the environment variable TRIAD_TEST_TOKEN/);
    const short = await runFailing(e.config, { env: { TRIAD_TEST_TOKEN: 'short' } });
    assert.equal(short.code, 1);
    assert.ok(!/\bshort\b/.test(short.stderr), 'the token is not printed');
    // Usage errors exit 2.
    const usage = await new Promise((resolve) => {
      import('node:child_process').then(({ spawn }) => {
        const p = spawn(process.env.TRIAD_BIN, ['serve']);
        p.once('exit', (code) => resolve(code));
      });
    });
    assert.equal(usage, 2);
  } finally {
    e.cleanup();
  }
});

test('a second server on the same database refuses to start; the lock goes with the first', async () => {
  const e = makeExperiment();
  try {
    const first = await startServer(e.config);
    const second = await runFailing(e.config);
    assert.equal(second.code, 1);
    assert.match(second.stderr, /is in use by another triad serve/);
    await first.stop('SIGKILL'); // the kernel drops the lock however the process ends
    const third = await startServer(e.config);
    assert.equal((await api(third.url, 'GET', '/api/v1/health')).status, 200);
    await third.stop();
  } finally {
    e.cleanup();
  }
});
