// nginx.test.mjs: the shipped reverse-proxy config (config/nginx/triad.conf)
// in front of a real `triad serve`: this test starts nginx itself on loopback
// (unprivileged ports, its own prefix, temp and log paths, a self-signed
// certificate made with openssl), checks TLS, the HTTP->HTTPS redirect and
// HSTS, completes an MTurk HIT through it in Chromium, and checks that the
// client's address arrives through the trusted proxy: the participant comes
// from ::1, nginx reaches triad from 127.0.0.1 (listen.trusted_proxies), and
// triad counts and logs the participant as ::1, not as the proxy, whatever
// X-Forwarded-For the client sends itself.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import https from 'node:https';
import http from 'node:http';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { writeStimulus } from '../integration/png.mjs';
import { ARGS, waitScreen, truthOf, play } from './study_helpers.mjs';

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const SHOTS = path.join(ROOT, 'build', 'screenshots');
const BIN = process.env.TRIAD_BIN;
const TOKEN = 'nginx-test-token-0123456789';
const NGINX = ['/usr/sbin/nginx', '/usr/bin/nginx'].find((p) => fs.existsSync(p));
const OPENSSL = spawnSync('openssl', ['version']).status === 0;
const skip = !BIN ? 'no TRIAD_BIN' : !NGINX ? 'nginx is not installed (Debian package nginx)' : !OPENSSL ? 'no openssl' : false;
const WAIT = 30000;

let tmp, triad, nginx, direct, viaNginx, triadLog = '', httpPort;
let cert;

function freePort(host) {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.once('error', reject);
    s.listen(0, host, () => { const p = s.address().port; s.close(() => resolve(p)); });
  });
}

/* The shipped site config with this test's ports, names and paths; every
 * replacement must match, so a change of the shipped file's shape fails here. */
function siteConf(triadPort, httpsPort, httpPortN) {
  let s = fs.readFileSync(path.join(ROOT, 'config', 'nginx', 'triad.conf'), 'utf8');
  const swaps = [
    ['server 127.0.0.1:8080;', `server 127.0.0.1:${triadPort};`],
    ['listen 80;', `listen 127.0.0.1:${httpPortN};`],
    ['listen [::]:80;', `listen [::1]:${httpPortN};`],
    ['listen 443 ssl http2;', `listen 127.0.0.1:${httpsPort} ssl http2;`],
    ['listen [::]:443 ssl http2;', `listen [::1]:${httpsPort} ssl http2;`],
    ['/etc/letsencrypt/live/study.example.org/fullchain.pem', path.join(tmp, 'cert.pem')],
    ['/etc/letsencrypt/live/study.example.org/privkey.pem', path.join(tmp, 'key.pem')],
  ];
  for (const [a, b] of swaps) {
    assert.ok(s.includes(a), `config/nginx/triad.conf has "${a}"`);
    s = s.split(a).join(b);
  }
  return s.replace(/server_name study\.example\.org;/g, 'server_name localhost;');
}

before(async () => {
  if (skip) return;
  tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-nginx-'));
  fs.chmodSync(tmp, 0o755);
  fs.mkdirSync(SHOTS, { recursive: true });
  const ssl = spawnSync('openssl', ['req', '-x509', '-newkey', 'rsa:2048', '-nodes', '-days', '1', '-subj', '/CN=localhost',
    '-addext', 'subjectAltName=IP:::1,IP:127.0.0.1,DNS:localhost',
    '-keyout', path.join(tmp, 'key.pem'), '-out', path.join(tmp, 'cert.pem')], { encoding: 'utf8' });
  assert.equal(ssl.status, 0, ssl.stderr);
  cert = fs.readFileSync(path.join(tmp, 'cert.pem'));

  // The study, made by triad init; small for a test.
  const imgs = [];
  for (let i = 0; i < 5; i++) { imgs.push(path.join(tmp, `n${i}.png`)); writeStimulus(imgs[i], i, 5, 64); }
  const dir = path.join(tmp, 'study');
  const r = spawnSync(BIN, ['init', dir, '--static', path.join(ROOT, 'static'), '--stimuli', ...imgs], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  const [triadPort, httpsPort] = [await freePort('127.0.0.1'), await freePort('127.0.0.1')];
  httpPort = await freePort('127.0.0.1');
  const file = path.join(dir, 'config.json');
  const cfg = JSON.parse(fs.readFileSync(file, 'utf8'));
  cfg.listen = { address: '127.0.0.1', port: triadPort, trusted_proxies: '127.0.0.1' };
  cfg.public_url = `https://[::1]:${httpsPort}`;
  cfg.access = { session_starts_per_ip: 1 };
  Object.assign(cfg.protocol, { delay_ms: 200, training_trials: 2, training_max_errors: 0, test_trials: 4, validation_trials: 1 });
  Object.assign(cfg.sampling, { batch_size: 10, responses_per_triplet: 3, max_iterations: 2, selector: 'random', final_cv: false, seed: 5 });
  cfg.study.questions = [];
  fs.writeFileSync(file, JSON.stringify(cfg, null, 2));
  triad = spawn(BIN, ['serve', file], { env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN }, stdio: ['ignore', 'pipe', 'pipe'] });
  triad.stdout.on('data', (d) => { triadLog += d; });
  triad.stderr.on('data', (d) => { triadLog += d; });
  await new Promise((resolve, reject) => {
    const t = setTimeout(() => reject(new Error('triad did not start:\n' + triadLog)), WAIT);
    const poll = setInterval(() => { if (/listening on/.test(triadLog)) { clearInterval(poll); clearTimeout(t); resolve(); } }, 50);
    triad.once('exit', (c) => { clearInterval(poll); clearTimeout(t); reject(new Error(`triad exited ${c}:\n${triadLog}`)); });
  });
  direct = `http://127.0.0.1:${triadPort}/`;

  // nginx with its own prefix: pid, logs and temp files under tmp.
  for (const d of ['logs', 'tmp']) fs.mkdirSync(path.join(tmp, d), { mode: 0o777 });
  fs.writeFileSync(path.join(tmp, 'site.conf'), siteConf(triadPort, httpsPort, httpPort));
  const T = (p) => path.join(tmp, p);
  fs.writeFileSync(T('nginx.conf'), [
    process.getuid && process.getuid() === 0 ? 'user root root;' : '',
    'daemon off;', 'worker_processes 1;', `pid ${T('nginx.pid')};`, `error_log ${T('logs/error.log')} info;`,
    'events { worker_connections 128; }',
    'http {',
    `  access_log ${T('logs/access.log')};`,
    `  client_body_temp_path ${T('tmp/body')};`, `  proxy_temp_path ${T('tmp/proxy')};`,
    `  fastcgi_temp_path ${T('tmp/fastcgi')};`, `  uwsgi_temp_path ${T('tmp/uwsgi')};`, `  scgi_temp_path ${T('tmp/scgi')};`,
    `  include ${T('site.conf')};`,
    '}', ''].join('\n'));
  const check = spawnSync(NGINX, ['-t', '-p', tmp, '-e', T('logs/error.log'), '-c', T('nginx.conf')], { encoding: 'utf8' });
  assert.equal(check.status, 0, 'nginx -t: ' + check.stderr);
  let nlog = '';
  nginx = spawn(NGINX, ['-p', tmp, '-e', T('logs/error.log'), '-c', T('nginx.conf')], { stdio: ['ignore', 'pipe', 'pipe'] });
  nginx.stderr.on('data', (d) => { nlog += d; });
  viaNginx = `https://[::1]:${httpsPort}/`;
  for (let i = 0; ; i++) {
    const up = await new Promise((res) => { const s = net.connect(httpsPort, '::1', () => { s.end(); res(true); }); s.on('error', () => res(false)); });
    if (up) break;
    if (i > 200 || nginx.exitCode !== null) throw new Error('nginx did not start: ' + nlog + fs.readFileSync(T('logs/error.log'), 'utf8'));
    await new Promise((r2) => setTimeout(r2, 50));
  }
});

after(async () => {
  if (nginx && nginx.exitCode === null) nginx.kill('SIGTERM');
  if (triad && triad.exitCode === null) triad.kill('SIGTERM');
  await new Promise((r) => setTimeout(r, 200));
  if (tmp) fs.rmSync(tmp, { recursive: true, force: true });
});

/* A request through nginx that verifies the certificate (our own CA: the self-signed one). */
function get(url, { headers = {}, method = 'GET', body } = {}) {
  return new Promise((resolve, reject) => {
    const u = new URL(url);
    const lib = u.protocol === 'https:' ? https : http;
    const req = lib.request({ hostname: u.hostname.replace(/^\[|\]$/g, ''), port: u.port, path: u.pathname + u.search, method,
      headers: { ...headers, ...(body ? { 'Content-Type': 'application/json' } : {}) }, ca: cert, servername: 'localhost' }, (res) => {
      let text = '';
      res.on('data', (d) => { text += d; });
      res.on('end', () => resolve({ status: res.statusCode, headers: res.headers, text }));
    });
    req.on('error', reject);
    if (body) req.write(JSON.stringify(body));
    req.end();
  });
}

test('a HIT through nginx (TLS): the page, the answers, and the client address via the trusted proxy', { skip, timeout: 300000 }, async () => {
  // TLS with the certificate verified, HSTS, and HTTP redirected to HTTPS.
  const health = await get(viaNginx + 'api/v1/health');
  assert.equal(health.status, 200, health.text);
  assert.match(health.headers['strict-transport-security'] || '', /max-age=31536000/);
  const redirect = await get(`http://[::1]:${httpPort}/?workerId=W`);
  assert.equal(redirect.status, 301);
  assert.match(redirect.headers.location, /^https:\/\/.*\/\?workerId=W$/);
  assert.match(triadLog, new RegExp(`participant link: https://\\[::1\\]:\\d+/\\?workerId=`));

  const ctx = await chromium.launchPersistentContext(fs.mkdtempSync(path.join(tmp, 'profile-')), {
    executablePath: '/usr/bin/chromium', args: ARGS, headless: true, viewport: { width: 1280, height: 800 },
    ignoreHTTPSErrors: true, // the self-signed certificate (checked above with it as the CA)
  });
  try {
    ctx.setDefaultTimeout(WAIT);
    const page = ctx.pages()[0] || (await ctx.newPage());
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await page.route('**/fake-mturk/mturk/externalSubmit', (route) => route.fulfill({ status: 200, contentType: 'text/html', body: '<p id="ok">ok</p>' }));
    await page.goto(viaNginx + '?workerId=WNGINX&assignmentId=ANGINX&hitId=HNGINX&turkSubmitTo=' + encodeURIComponent(viaNginx + 'fake-mturk'));
    await waitScreen(page, 'consent');
    await page.click('#consent-yes');
    await page.click('#start');
    const shot = (p, name) => p.screenshot({ path: path.join(SHOTS, 'nginx-' + name + '.png'), fullPage: true });
    const r = await play(page, { truth: (srcs) => truthOf(direct, TOKEN, srcs), shot, shots: 'laptop-trial' });
    assert.equal(r.screen, 'done');
    assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'accepted');
    await shot(page, 'laptop-done');
    await page.click('#mturk-submit');
    await page.waitForSelector('#ok');
    assert.deepEqual(errors, []);
  } finally {
    await ctx.close();
  }
  const parts = JSON.parse((await get(direct + 'api/v1/admin/participants', { headers: { Authorization: 'Bearer ' + TOKEN } })).text);
  const me = parts.participants.find((p) => p.worker_id === 'WNGINX');
  assert.equal(me.outcome, 'accepted');

  // The client address: access.session_starts_per_ip is 1. The HIT's start was
  // counted for ::1 (the browser), through nginx from 127.0.0.1 (trusted).
  // Another start through nginx from ::1 is over the budget, even with a forged
  // X-Forwarded-For (nginx replaces the header) ...
  const forged = await get(viaNginx + 'api/v1/sessions', { method: 'POST', body: { worker_id: 'WFORGED' }, headers: { 'X-Forwarded-For': '198.51.100.9' } });
  assert.equal(forged.status, 429, forged.text);
  // ... while the proxy's own address, 127.0.0.1 (a direct request), still has its budget.
  const own = await get(direct + 'api/v1/sessions', { method: 'POST', body: { worker_id: 'WDIRECT' } });
  assert.equal(own.status, 201, own.text);
  // And triad's log names the participant's address for a failed admin login through nginx.
  const bad = await get(viaNginx + 'api/v1/admin/status', { headers: { Authorization: 'Bearer wrong-token-0123456789' } });
  assert.equal(bad.status, 401);
  await new Promise((res) => setTimeout(res, 200));
  assert.match(triadLog, /admin auth failed: GET \/api\/v1\/admin\/status from ::1\b/);
  assert.doesNotMatch(triadLog, /from 198\.51\.100\.9/);
});

const ANALYZE = spawnSync('systemd-analyze', ['--version']).status === 0;
test('the shipped systemd unit passes systemd-analyze verify', { skip: !BIN ? 'no TRIAD_BIN' : !ANALYZE ? 'no systemd-analyze' : false }, () => {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-unit-'));
  try {
    const unit = fs.readFileSync(path.join(ROOT, 'config', 'systemd', 'triad.service'), 'utf8');
    assert.match(unit, /^ExecStart=\/usr\/local\/bin\/triad serve \/srv\/study\/config\.json$/m);
    const file = path.join(dir, 'triad.service');
    fs.writeFileSync(file, unit.replace('/usr/local/bin/triad', BIN)); // the binary must exist for verify
    const v = spawnSync('systemd-analyze', ['verify', file], { encoding: 'utf8' });
    assert.equal(v.status, 0, v.stderr);
    assert.equal(v.stderr.split('\n').filter((l) => l.includes('triad.service')).join('\n'), '', 'no warnings about the unit');
  } finally {
    fs.rmSync(dir, { recursive: true, force: true });
  }
});
