// media_types.test.mjs: every POST route takes a JSON body sent as
// application/json, and nothing else: no Content-Type, text/plain (what a page
// on another site may post without asking) and form-urlencoded are 415 and
// change nothing (server/README.md, Hardening). The list of routes is read
// from server/api/routes.c, so a new POST route must be added here.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import http from 'node:http';
import { mkdtempSync, writeFileSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { makeExperiment, startServer, api, admin, sleep, parseCsv } from './helpers.mjs';

const ROOT = new URL('../..', import.meta.url).pathname;
const BAD_TYPES = [null, 'text/plain', 'text/plain;charset=UTF-8', 'application/x-www-form-urlencoded', 'multipart/form-data; boundary=x'];

// A POST with exactly the headers given (fetch would add text/plain to a string body).
function rawPost(base, path, body, type) {
  return new Promise((resolve, reject) => {
    const u = new URL(base + path);
    const headers = { 'Content-Length': Buffer.byteLength(body) };
    if (type) headers['Content-Type'] = type;
    const req = http.request({ hostname: u.hostname, port: u.port, path: u.pathname, method: 'POST', headers }, (res) => {
      let text = '';
      res.on('data', (d) => { text += d; });
      res.on('end', () => resolve({ status: res.statusCode, text }));
    });
    req.on('error', reject);
    req.end(body);
  });
}

async function refused(base, path, body) {
  for (const type of BAD_TYPES) {
    const r = await rawPost(base, path, JSON.stringify(body), type);
    assert.equal(r.status, 415, `${path} with ${type}: ${r.text}`);
    assert.equal(JSON.parse(r.text).error.code, 'unsupported_media_type');
  }
}

const tested = new Set();
const post = (base, path, body, route) => { tested.add(route); return refused(base, path, body); };

test('triplet study: the POST routes refuse every body that is not application/json, and store nothing', async () => {
  const exp = makeExperiment({ extra: { study: { questions: [{ id: 'age', label: 'Age?', type: 'text' }] } } });
  const srv = await startServer(exp.config);
  try {
    const base = srv.url;
    await post(base, '/api/v1/sessions', { worker_id: 'CT0' }, '/api/v1/sessions');
    const workers = parseCsv((await admin(base, '/api/v1/admin/export/participants.csv')).text).map((x) => x.worker_id);
    assert.deepEqual(workers, [], 'no session was stored');
    const s = (await api(base, 'POST', '/api/v1/sessions', { worker_id: 'CT1' })).json.session;
    const t = (await api(base, 'GET', `/api/v1/sessions/${s}/trial`)).json.trial;
    await sleep(60);
    await post(base, `/api/v1/sessions/${s}/answer`, { trial_id: t.id, pair: [0, 1], rt_ms: 50 }, '/api/v1/sessions/*/answer');
    const again = (await api(base, 'GET', `/api/v1/sessions/${s}/trial`)).json.trial;
    assert.equal(again.id, t.id, 'the trial is still unanswered');
    await post(base, `/api/v1/sessions/${s}/questions`, { answers: { age: '30' } }, '/api/v1/sessions/*/questions');
    assert.equal(parseCsv((await admin(base, '/api/v1/admin/export/questions.csv')).text).length, 0);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('matching study: the POST routes refuse every body that is not application/json; the intro does not advance', async () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-ct-'));
  const metals = JSON.parse(readFileSync(join(ROOT, 'config', 'demo-space.json'), 'utf8')).ids;
  const config = join(dir, 'config.json');
  writeFileSync(config, JSON.stringify({
    name: 'ct', kind: 'matching', listen: { address: '127.0.0.1', port: 0 },
    database: join(dir, 'match.db'), admin_token_env: 'TRIAD_TEST_TOKEN', static_dir: join(ROOT, 'static'),
    stimuli: metals.map((id) => ({ id, image: `stimuli/merl-metals/${id}.png` })),
    space: { embedding: join(ROOT, 'config', 'demo-space.json'), images: join(ROOT, 'static', 'space', 'stpeters') },
    matching: {
      intro_min_ms: 50, image_size: 32, training: { start: 'gold-paint', target: 'nickel' },
      tasks: [{ id: 'glossy', start: 'aventurnine', target: 'chrome' }],
    },
  }));
  const srv = await startServer(config);
  try {
    const base = srv.url;
    await post(base, '/api/v1/match/sessions', { worker_id: 'M0' }, '/api/v1/match/sessions');
    const s = (await api(base, 'POST', '/api/v1/match/sessions', { worker_id: 'M1' })).json.session;
    await sleep(100);
    await post(base, `/api/v1/match/sessions/${s}/intro`, {}, '/api/v1/match/sessions/*/intro');
    assert.equal((await api(base, 'GET', `/api/v1/match/sessions/${s}`)).json.phase, 'intro');
    const r = await api(base, 'POST', `/api/v1/match/sessions/${s}/intro`, {});
    assert.equal(r.status, 200, r.text);
    const trial = r.json.trial.id;
    await post(base, `/api/v1/match/sessions/${s}/ops`, { trial_id: trial, ops: [{ seq: 0, type: 'undo', point: [0, 0, 0], client_ms: 1 }] }, '/api/v1/match/sessions/*/ops');
    await post(base, `/api/v1/match/sessions/${s}/finish`, { trial_id: trial }, '/api/v1/match/sessions/*/finish');
    await post(base, `/api/v1/match/sessions/${s}/rating`, { trial_id: trial, rating: 3 }, '/api/v1/match/sessions/*/rating');
    const st = (await api(base, 'GET', `/api/v1/match/sessions/${s}`)).json;
    assert.equal(st.phase, 'training');
    assert.equal(st.trial.id, trial);
  } finally {
    await srv.stop();
    rmSync(dir, { recursive: true, force: true });
  }
});

test('every POST route of routes.c was tried above', () => {
  const routes = readFileSync(join(ROOT, 'server', 'api', 'routes.c'), 'utf8');
  const posts = [...routes.matchAll(/\{"POST", "([^"]+)"/g)].map((m) => m[1]).sort();
  assert.deepEqual([...tested].sort(), posts);
});
