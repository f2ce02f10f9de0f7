// abuse.test.mjs: a bounded, loopback-only HTTP abuse run against one server:
// racing and duplicated answers, parallel duplicate session starts, slowloris
// (partial headers and bodies held open past a short listen.timeout_s),
// bogus and conflicting Content-Length, invalid UTF-8, very long URLs and
// headers, percent-encoded path tricks, HEAD/OPTIONS, and the security
// headers. At the end the server must still answer and the database must count
// every answer exactly once.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import net from 'node:net';
import { makeExperiment, startServer, api, admin, startSession, sleep, trainingPair, parseCsv } from './helpers.mjs';

const DELAY = 20;
const PER_IP = 100;
let exp, srv, base, port;
before(async () => {
  exp = makeExperiment({
    n: 8,
    protocol: { delay_ms: DELAY, training_trials: 2, training_max_errors: 2, test_trials: 4, validation_trials: 1 },
    sampling: { batch_size: 40, responses_per_triplet: 5 },
    extra: { listen: { address: '127.0.0.1', port: 0, timeout_s: 2, max_connections_per_ip: PER_IP } },
  });
  srv = await startServer(exp.config);
  base = srv.url;
  port = Number(new URL(base).port);
});
after(async () => {
  const { code, signal } = await srv.stop();
  assert.equal(code, 0, `server exit ${code} ${signal}: ${srv.stderr().slice(-2000)}`);
  exp.cleanup();
});

// Sends raw bytes on a fresh connection; resolves with everything the server
// sent until it closed (or until waitMs), and whether it closed.
function rawSend(bytes, { waitMs = 3000, end = false } = {}) {
  return new Promise((resolve) => {
    const sock = net.connect(port, '127.0.0.1');
    const chunks = [];
    let closed = false;
    const timer = setTimeout(() => { sock.destroy(); finish(); }, waitMs);
    function finish() { clearTimeout(timer); const text = Buffer.concat(chunks).toString('latin1'); resolve({ text, closed, status: Number((text.match(/^HTTP\/1\.\d (\d{3})/) || [])[1] || 0) }); }
    sock.on('data', (d) => chunks.push(d));
    sock.on('error', () => {});
    sock.on('close', () => { closed = true; finish(); });
    sock.write(bytes);
    if (end) sock.end();
  });
}

const req = (head, body = '') => Buffer.concat([Buffer.from(head.replace(/\n/g, '\r\n') + '\r\n\r\n', 'latin1'), Buffer.isBuffer(body) ? body : Buffer.from(body, 'latin1')]);

// An answer is idempotent (a duplicate gets the first reply), so, like the
// page, the test retries one whose pooled keep-alive connection the server
// closed at its 2 s idle timeout just as it was reused (a busy machine).
async function answer(session, trial, pair, rt = DELAY + 5) {
  const post = () => api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: trial.id, pair, rt_ms: rt });
  try {
    return await post();
  } catch {
    return post();
  }
}

async function currentTrial(session) {
  const t = await api(base, 'GET', `/api/v1/sessions/${session}/trial`);
  assert.equal(t.status, 200, t.text);
  return t.json;
}

test('concurrent sessions racing on their answers: one stored answer per trial, same reply to every duplicate', async () => {
  const sessions = await Promise.all([0, 1, 2, 3, 4, 5].map((i) => startSession(base, `RACE${i}`)));
  for (let step = 0; step < 3; step++) {
    const trials = await Promise.all(sessions.map(async (s) => (await currentTrial(s)).trial));
    await sleep(DELAY + 10);
    // Each session: 6 identical POSTs and 2 with a different pair, all at once.
    const results = await Promise.all(sessions.flatMap((s, i) => {
      const t = trials[i];
      const good = t.phase === 'training' ? trainingPair(t) : [0, 1];
      const other = [0, 1, 2].filter((p) => !good.includes(p)).concat(good[0]).sort();
      return [...Array(6).fill(good), other, other].map((pair) => answer(s, t, pair).then((r) => ({ s, t, pair, r })));
    }));
    for (const s of sessions) {
      const mine = results.filter((x) => x.s === s);
      const ok = mine.filter((x) => x.r.status === 200);
      assert.ok(ok.length >= 1, `no answer accepted: ${mine.map((x) => x.r.status + x.r.text).join(' | ')}`);
      // Every accepted POST carries the same pair and gets the same reply.
      assert.equal(new Set(ok.map((x) => x.pair.join())).size, 1, 'two different answers accepted for one trial');
      assert.equal(new Set(ok.map((x) => x.r.text)).size, 1);
      for (const x of mine.filter((y) => y.r.status !== 200)) {
        assert.equal(x.r.status, 409, x.r.text);
        assert.match(x.r.json.error.code, /already_answered|not_current/);
      }
    }
  }
  // The database has exactly one response row per answered trial.
  const csv = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv')).text);
  for (let i = 0; i < sessions.length; i++) {
    const rows = csv.filter((r) => r.worker_id === `RACE${i}`);
    assert.equal(rows.length, 3, `RACE${i}: 2 training + 1 test trial answered`);
    assert.equal(new Set(rows.map((r) => r.trial_id)).size, 3, 'no trial twice');
  }
});

test('parallel duplicate session starts create one session per worker', async () => {
  const same = await Promise.all(Array.from({ length: 16 }, () => api(base, 'POST', '/api/v1/sessions', { worker_id: 'DUPW', assignment_id: 'A1' })));
  const created = same.filter((r) => r.status === 201);
  assert.equal(created.length, 1, same.map((r) => r.status).join());
  for (const r of same) {
    assert.ok(r.status === 201 || r.status === 200, r.text);
    assert.equal(r.json.session, created[0].json.session); // the lost-reply resume
  }
  const other = await Promise.all(Array.from({ length: 8 }, (_, i) => api(base, 'POST', '/api/v1/sessions', { worker_id: 'DUPX', assignment_id: `B${i}` })));
  assert.equal(other.filter((r) => r.status === 201).length, 1, other.map((r) => r.status).join());
  for (const r of other.filter((x) => x.status !== 201)) assert.equal(r.json.error.code, 'repeat_worker');
  const ps = (await admin(base, '/api/v1/admin/participants')).json.participants;
  assert.equal(ps.filter((p) => p.worker_id === 'DUPW').length, 1);
  assert.equal(ps.filter((p) => p.worker_id === 'DUPX').length, 1);
});

test('slowloris: partial headers and bodies are dropped after listen.timeout_s; others are served meanwhile', async () => {
  const t0 = Date.now();
  const body = JSON.stringify({ worker_id: 'SLOWW' });
  const slow = [
    ...Array.from({ length: 6 }, () => rawSend('GET /api/v1/health HTTP/1.1\r\nHost: x\r\nX-Slow: ', { waitMs: 8000 })),
    ...Array.from({ length: 6 }, () => rawSend(req(`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: ${body.length}`, body.slice(0, 10)), { waitMs: 8000 })),
  ];
  for (let i = 0; i < 5; i++) {
    assert.equal((await api(base, 'GET', '/api/v1/health')).status, 200);
    await sleep(50);
  }
  const res = await Promise.all(slow);
  const took = Date.now() - t0;
  for (const r of res) assert.ok(r.closed, 'the server closed the stalled connection');
  assert.ok(took < 7500, `stalled connections were closed after ${took} ms`);
  const ps = (await admin(base, '/api/v1/admin/participants')).json.participants;
  assert.equal(ps.filter((p) => p.worker_id === 'SLOWW').length, 0, 'a partial body stored nothing');
});

test('bogus and conflicting Content-Length and framing are refused, nothing stored', async () => {
  const b = JSON.stringify({ worker_id: 'CLW' });
  const cases = [
    [`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: abc\nConnection: close`, b, 400],
    [`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: -1\nConnection: close`, b, 400],
    [`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: 99999999999999999999999\nConnection: close`, b, 413],
    [`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: ${b.length}\nContent-Length: 500\nConnection: close`, b, 400],
    [`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: ${b.length}\nTransfer-Encoding: chunked\nConnection: close`, `${b.length.toString(16)}\r\n${b}\r\n0\r\n\r\n`, 400],
  ];
  for (const [head, body, status] of cases) {
    const r = await rawSend(req(head, body));
    assert.equal(r.status, status, `${head.split('\n').slice(3, 5).join(' ')} -> ${r.text.slice(0, 200)}`);
  }
  // A Content-Length shorter than the body: the rest is a (malformed) next request.
  const short = await rawSend(req(`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: 5`, b + 'GARBAGE'), { waitMs: 1500 });
  assert.equal(short.status, 400);
  const ps = (await admin(base, '/api/v1/admin/participants')).json.participants;
  assert.equal(ps.filter((p) => p.worker_id === 'CLW').length, 0);
});

test('invalid UTF-8 in ids and bodies is 400 or 404 as JSON, never stored', async () => {
  const bad = Buffer.concat([Buffer.from('{"worker_id": "W'), Buffer.from([0xff, 0xfe, 0xc3]), Buffer.from('"}')]);
  const r = await rawSend(req(`POST /api/v1/sessions HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: ${bad.length}\nConnection: close`, bad));
  assert.equal(r.status, 400, r.text);
  assert.match(r.text, /"code":"bad_json"/);
  const s = await startSession(base, 'UTF8W');
  const t = (await currentTrial(s)).trial;
  await sleep(DELAY + 10);
  const badTrial = Buffer.concat([Buffer.from('{"trial_id": "'), Buffer.from([0xc0, 0xaf]), Buffer.from('", "pair": [0, 1], "rt_ms": 30}')]);
  const a = await rawSend(req(`POST /api/v1/sessions/${s}/answer HTTP/1.1\nHost: x\nContent-Type: application/json\nContent-Length: ${badTrial.length}\nConnection: close`, badTrial));
  assert.equal(a.status, 400, a.text);
  for (const path of [`/api/v1/sessions/${s.slice(0, 46)}%ff%fe/trial`, '/api/v1/sessions/%c0%ae%c0%ae/trial', '/api/v1/sessions/\xff\xfe/trial']) {
    const g = await rawSend(req(`GET ${path} HTTP/1.1\nHost: x\nConnection: close`));
    assert.ok(g.status === 404 || g.status === 400, `${path}: ${g.text.slice(0, 200)}`);
  }
  // The trial still takes its real answer.
  assert.equal((await answer(s, t, trainingPair(t))).status, 200);
});

test('very long URLs and headers are refused and the server keeps serving', async () => {
  const longUrl = await rawSend(req(`GET /${'a'.repeat(100000)} HTTP/1.1\nHost: x\nConnection: close`));
  assert.ok([400, 413, 414, 431].includes(longUrl.status) || (longUrl.closed && longUrl.status === 0), longUrl.text.slice(0, 120));
  const longHeader = await rawSend(req(`GET /api/v1/health HTTP/1.1\nHost: x\nX-Big: ${'b'.repeat(100000)}\nConnection: close`));
  assert.ok([400, 413, 431].includes(longHeader.status) || (longHeader.closed && longHeader.status === 0), longHeader.text.slice(0, 120));
  const many = await rawSend(req(`GET /api/v1/health HTTP/1.1\nHost: x\n${Array.from({ length: 4000 }, (_, i) => `X-${i}: y`).join('\n')}\nConnection: close`));
  assert.ok([400, 413, 431].includes(many.status) || (many.closed && many.status === 0), many.text.slice(0, 120));
  const longToken = await api(base, 'GET', `/api/v1/sessions/${'f'.repeat(4000)}/trial`);
  assert.equal(longToken.status, 404);
  assert.equal((await api(base, 'GET', '/api/v1/health')).status, 200);
});

test('percent-encoded path tricks never leave the static folder or reach another route', async () => {
  const tricks = ['/%2e%2e/config.json', '/%2E%2E%2Fconfig.json', '/%252e%252e/config.json', '/img/%2e%2e%2f%2e%2e%2fconfig.json',
    '/..%5cconfig.json', '/img\\..\\..\\config.json', '/%5c..%5cconfig.json', '/index.html%00.png', '/img/s0.png%00',
    '/%00', '/img/%2e', '/./index.html', '/img//s0.png', '/%2fetc%2fpasswd', '/..;/config.json', '/%c0%ae%c0%ae/config.json',
    '/exp.db', '/%65xp.db', '/api/v1/sessions/%2e%2e/trial', '/api/v1/sessions/..%2f..%2fadmin%2fstatus/trial',
    '/api/v1/health%00', '/api/v1/health/', '/api/v1//health'];
  for (const path of tricks) {
    const r = await rawSend(req(`GET ${path} HTTP/1.1\nHost: x\nConnection: close`));
    assert.ok(r.status === 404 || r.status === 400, `${path} -> ${r.text.slice(0, 160)}`);
    assert.ok(!r.text.includes('"stimuli"') && !r.text.includes('SQLite format') && !r.text.includes('root:'), path);
  }
  // An encoded slash is decoded before routing, so this is the admin route:
  // still behind the token.
  for (const path of ['/api%2fv1%2fadmin%2fstatus', '/api/v1/admin%2fstatus', '/%61pi/v1/admin/status']) {
    const r = await rawSend(req(`GET ${path} HTTP/1.1\nHost: x\nConnection: close`));
    assert.ok(r.status === 401 || r.status === 404, `${path} -> ${r.text.slice(0, 160)}`);
  }
});

test('HEAD and OPTIONS: HEAD works on every GET route without a body; OPTIONS names the allowed methods', async () => {
  for (const path of ['/api/v1/health', '/index.html', '/img/s0.png']) {
    const r = await rawSend(req(`HEAD ${path} HTTP/1.1\nHost: x\nConnection: close`));
    assert.equal(r.status, 200, `${path}: ${r.text}`);
    assert.equal(r.text.split('\r\n\r\n')[1], '', 'no body');
  }
  const o = await rawSend(req('OPTIONS /api/v1/sessions HTTP/1.1\nHost: x\nConnection: close'));
  assert.equal(o.status, 405);
  assert.match(o.text, /\r\nAllow: POST\r\n/i);
  const star = await rawSend(req('OPTIONS * HTTP/1.1\nHost: x\nConnection: close'));
  assert.ok(star.status >= 400 && star.status < 500, star.text.slice(0, 100));
  const weird = await rawSend(req('BREW /api/v1/health HTTP/1.1\nHost: x\nConnection: close'));
  assert.equal(weird.status, 405);
});

test('security headers: nosniff everywhere, no-store on the API, a CSP on the pages', async () => {
  for (const path of ['/api/v1/health', '/api/v1/nothing', '/api/v1/admin/status']) {
    const r = await api(base, 'GET', path);
    assert.equal(r.headers.get('x-content-type-options'), 'nosniff', path);
    assert.equal(r.headers.get('cache-control'), 'no-store', path);
  }
  const err405 = await api(base, 'DELETE', '/api/v1/health');
  assert.equal(err405.headers.get('cache-control'), 'no-store');
  const page = await api(base, 'GET', '/index.html');
  const csp = page.headers.get('content-security-policy');
  assert.match(csp, /default-src 'self'/);
  assert.match(csp, /script-src 'self'(;|$)/);
  assert.match(csp, /object-src 'none'/);
  assert.doesNotMatch(csp, /unsafe-inline|unsafe-eval|frame-ancestors/); // MTurk frames the page
  assert.equal(page.headers.get('x-content-type-options'), 'nosniff');
  assert.equal(page.headers.get('referrer-policy'), 'no-referrer');
  assert.equal(page.headers.get('x-frame-options'), null);
  const img = await api(base, 'GET', '/img/s0.png');
  assert.equal(img.headers.get('x-content-type-options'), 'nosniff');
  assert.equal(img.headers.get('content-security-policy'), null);
});

test('listen.max_connections_per_ip caps one address; the server recovers when they close', async () => {
  const socks = [];
  let refused = 0;
  for (let i = 0; i < PER_IP + 10; i++) {
    const sock = net.connect(port, '127.0.0.1');
    sock.on('error', () => {});
    sock.on('close', () => { refused++; });
    socks.push(sock);
    await new Promise((r) => sock.once('connect', r));
  }
  await sleep(300);
  assert.ok(refused >= 10, `${refused} of ${PER_IP + 10} connections closed at once`);
  for (const s of socks) s.destroy();
  await sleep(300);
  assert.equal((await api(base, 'GET', '/api/v1/health')).status, 200);
});

test('afterwards the server is up and every answer is counted once', async () => {
  assert.equal((await api(base, 'GET', '/api/v1/health')).status, 200);
  // Play one session through, answering every trial three times in parallel.
  const s = await startSession(base, 'FINALW');
  let answered = 0;
  for (;;) {
    const cur = await currentTrial(s);
    if (cur.state === 'done') break;
    const t = cur.trial;
    await sleep(DELAY + 10);
    const pair = t.phase === 'training' ? trainingPair(t) : [0, 2];
    const rs = await Promise.all([answer(s, t, pair), answer(s, t, pair), answer(s, t, pair)]);
    for (const r of rs) assert.equal(r.status, 200, r.text);
    answered++;
  }
  assert.equal(answered, 2 + 4 + 1);
  const rows = parseCsv((await admin(base, '/api/v1/admin/export/responses.csv')).text).filter((r) => r.worker_id === 'FINALW');
  assert.equal(rows.length, 2 + 4 + 1, 'training, test and validation rows, once each');
  assert.equal(new Set(rows.map((r) => r.trial_id)).size, rows.length);
  const status = (await admin(base, '/api/v1/admin/status')).json;
  assert.equal(status.participants.started, (await admin(base, '/api/v1/admin/participants')).json.participants.length);
  assert.equal(srv.proc.exitCode, null);
});
