// strict.test.mjs: the strict HTTP details (server/README.md, Hardening): HEAD
// on a trial has no side effect, the media type must be exactly
// application/json (parameters allowed), HTTP/1.1 needs exactly one Host
// header, and a NUL byte in a header is refused instead of silently cutting the
// value.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import net from 'node:net';
import { execFileSync } from 'node:child_process';
import { makeExperiment, startServer, api, startSession } from './helpers.mjs';

let exp, srv, port;
before(async () => {
  exp = makeExperiment({ sampling: { max_iterations: 1000 } });
  srv = await startServer(exp.config);
  port = Number(new URL(srv.url).port);
});
after(async () => {
  await srv.stop();
  exp.cleanup();
});

// Sends raw bytes on a fresh connection; resolves with the status line's code
// and the text the server sent until it closed (or 3 s).
function raw(bytes) {
  return new Promise((resolve) => {
    const sock = net.connect(port, '127.0.0.1');
    const chunks = [];
    const timer = setTimeout(() => sock.destroy(), 3000);
    sock.on('data', (d) => {
      chunks.push(d);
      if (Buffer.concat(chunks).includes('\r\n\r\n')) { clearTimeout(timer); sock.destroy(); }
    });
    sock.on('error', () => {});
    sock.on('close', () => {
      const text = Buffer.concat(chunks).toString('latin1');
      resolve({ status: Number((text.match(/^HTTP\/1\.[01] (\d{3})/) || [0, 0])[1]), text });
    });
    sock.write(Buffer.isBuffer(bytes) ? bytes : Buffer.from(bytes, 'latin1'));
  });
}

const served = () => execFileSync('sqlite3', [exp.db, 'SELECT count(*) FROM trials WHERE served_at IS NOT NULL'],
  { encoding: 'utf8' }).trim();

test('HEAD on /trial is refused and serves nothing; GET then serves it', async () => {
  const s = await startSession(srv.url, 'HEADER1');
  const before = served();
  const h = await api(srv.url, 'HEAD', `/api/v1/sessions/${s}/trial`);
  assert.equal(h.status, 405);
  assert.equal(h.headers.get('allow'), 'GET');
  assert.equal(served(), before, 'HEAD served no trial');
  const g = await api(srv.url, 'GET', `/api/v1/sessions/${s}/trial`);
  assert.equal(g.status, 200);
  assert.equal(Number(served()), Number(before) + 1);
  // Other GET resources still answer HEAD.
  assert.equal((await api(srv.url, 'HEAD', '/api/v1/health')).status, 200);
});

test('only application/json, exactly, with optional parameters', async () => {
  const post = (type, worker) => api(srv.url, 'POST', '/api/v1/sessions', JSON.stringify({ worker_id: worker }), { 'Content-Type': type });
  for (const type of ['application/jsonx', 'application/json-seq', 'application/json5', 'text/plain', 'application/jso']) {
    const r = await post(type, 'MT0');
    assert.equal(r.status, 415, type);
    assert.equal(r.json.error.code, 'unsupported_media_type');
  }
  let i = 1;
  for (const type of ['application/json', 'Application/JSON', 'application/json; charset=utf-8', 'application/json ;charset=UTF-8']) {
    assert.equal((await post(type, `MT${i++}`)).status, 201, type);
  }
});

test('HTTP/1.1 without Host (or with two) is a 400; HTTP/1.0 may omit it', async () => {
  const none = await raw('GET /api/v1/health HTTP/1.1\r\nConnection: close\r\n\r\n');
  assert.equal(none.status, 400, none.text);
  assert.match(none.text, /Host/);
  const two = await raw('GET /api/v1/health HTTP/1.1\r\nHost: a\r\nHost: b\r\nConnection: close\r\n\r\n');
  assert.equal(two.status, 400, two.text);
  const ok = await raw('GET /api/v1/health HTTP/1.1\r\nHost: a\r\nConnection: close\r\n\r\n');
  assert.equal(ok.status, 200, ok.text);
  const old = await raw('GET /api/v1/health HTTP/1.0\r\n\r\n');
  assert.equal(old.status, 200, old.text);
});

test('a NUL byte in a header is refused wherever it is', async () => {
  const cases = [
    'GET /api/v1/health HTTP/1.1\r\nHost: a\r\nX-A: a\0b\r\nConnection: close\r\n\r\n', // a middle header
    'GET /api/v1/health HTTP/1.1\r\nHost: a\r\nConnection: close\r\nX-A: a\0b\r\n\r\n', // the last one
    'GET /api/v1/health HTTP/1.1\r\nHost: a\0.evil\r\nConnection: close\r\n\r\n',      // Host itself
    'GET /api/v1/health HTTP/1.1\nHost: a\nX-A: a\0b\nConnection: close\n\n',           // bare LF lines
    'GET /api/v1/health HTTP/1.1\r\nHost: a\r\nX-A: a\0\r\nConnection: close\r\n\r\n',  // a trailing NUL
  ];
  for (const c of cases) {
    const r = await raw(c);
    assert.equal(r.status, 400, JSON.stringify(c) + ' -> ' + r.text.slice(0, 200));
  }
  // Without the NUL the same requests pass (bare LF included).
  for (const c of cases.slice(0, 4)) {
    const r = await raw(c.replace('\0', ''));
    assert.equal(r.status, 200, JSON.stringify(c.replace('\0', '')) + ' -> ' + r.text.slice(0, 200));
  }
  // A folded (obs-fold) header is refused too (RFC 9112 §5.2 allows that).
  const folded = await raw('GET /api/v1/health HTTP/1.1\r\nHost: a\r\nX-A: one\r\n two\r\nConnection: close\r\n\r\n');
  assert.equal(folded.status, 400, folded.text);
  // A NUL in the request line never reaches a handler either.
  const line = await raw('GET /api/v1/he\0alth HTTP/1.1\r\nHost: a\r\nConnection: close\r\n\r\n');
  assert.ok(line.status >= 400 || line.status === 0, line.text);
});
