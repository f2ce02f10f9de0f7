// helpers.mjs: shared by the HTTP integration tests: a temporary experiment
// (tiny PNG stimuli, config, database), starting and stopping `triad serve`
// on a free port, and small API clients that play sessions.
import { spawn, execFile } from 'node:child_process';
import { mkdtempSync, mkdirSync, writeFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { grayPng } from './admin_helpers.mjs';

export const BIN = process.env.TRIAD_BIN || new URL('../../build/triad', import.meta.url).pathname;
export const TOKEN = 'test-admin-token-0123456789';


export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// Makes a temporary experiment folder. n stimuli s0..s{n-1}; training triplets
// are two copies of one stimulus plus another, so the right pair is the two
// equal images. Returns {dir, config, db, write(patch)}.
export function makeExperiment({ n = 6, protocol = {}, sampling = {}, extra = {} } = {}) {
  const dir = mkdtempSync(join(tmpdir(), 'triad-it-'));
  mkdirSync(join(dir, 'static', 'img'), { recursive: true });
  const stimuli = [];
  for (let i = 0; i < n; i++) {
    // 16x16 gray: room for the server's pixel variants (protocol.image_variants).
    writeFileSync(join(dir, 'static', 'img', `s${i}.png`), grayPng(16, 40 + ((i * 37) % 200)));
    stimuli.push({ id: `s${i}`, image: `img/s${i}.png` });
  }
  writeFileSync(join(dir, 'static', 'index.html'), '<!doctype html><title>triad test</title>\n');
  writeFileSync(join(dir, 'static', 'app.js'), 'console.log(1);\n');
  writeFileSync(join(dir, 'static', 'style.css'), 'body{}\n');
  const training = [];
  for (let i = 0; i < 4; i++) {
    const a = `s${i % n}`, b = `s${(i + 1) % n}`;
    training.push({ stimuli: [a, a, b], pair: [0, 1] });
  }
  const cfg = {
    '//': 'integration test experiment',
    name: 'it',
    listen: { address: '127.0.0.1', port: 0 },
    database: 'exp.db',
    admin_token_env: 'TRIAD_TEST_TOKEN',
    static_dir: 'static',
    stimuli,
    training,
    protocol: {
      delay_ms: 20, training_trials: 2, training_max_errors: 0, test_trials: 4,
      validation_trials: 1, validation_min_consistency: 0.8, assignment_timeout_s: 3600,
      ...protocol,
    },
    sampling: { selector: 'random', batch_size: 8, responses_per_triplet: 1, max_iterations: 3, seed: 42, ...sampling },
    ...extra,
  };
  const config = join(dir, 'config.json');
  writeFileSync(config, JSON.stringify(cfg, null, 2));
  return { dir, config, db: join(dir, 'exp.db'), cfg, cleanup: () => rmSync(dir, { recursive: true, force: true }) };
}

// Starts `triad serve config`; resolves when it prints its URL.
export function startServer(config, { env = {}, timeoutMs = 30000 } = {}) {
  return new Promise((resolve, reject) => {
    const proc = spawn(BIN, ['serve', config], {
      env: { ...process.env, TRIAD_TEST_TOKEN: TOKEN, ...env },
      stdio: ['ignore', 'pipe', 'pipe'],
    });
    let out = '', err = '';
    const timer = setTimeout(() => { proc.kill('SIGKILL'); reject(new Error('server did not start: ' + err)); }, timeoutMs);
    proc.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/listening on (http:\/\/[^\s]+)/);
      if (m) {
        clearTimeout(timer);
        const server = {
          url: m[1], proc, stdout: () => out, stderr: () => err,
          exited: new Promise((r) => proc.once('exit', (code, signal) => r({ code, signal }))),
        };
        server.stop = async (signal = 'SIGTERM') => { if (proc.exitCode === null && proc.signalCode === null) proc.kill(signal); return server.exited; };
        resolve(server);
      }
    });
    proc.stderr.on('data', (d) => { err += d; });
    proc.once('exit', (code) => { clearTimeout(timer); reject(new Error(`server exited (${code}) before listening: ${err}`)); });
  });
}

// Runs `triad serve config` expecting it to fail; resolves {code, stderr}.
export function runFailing(config, { env = {} } = {}) {
  return new Promise((resolve) => {
    const proc = spawn(BIN, ['serve', config], { env: { ...process.env, TRIAD_TEST_TOKEN: TOKEN, ...env } });
    let err = '';
    proc.stderr.on('data', (d) => { err += d; });
    const timer = setTimeout(() => proc.kill('SIGKILL'), 10000);
    proc.once('exit', (code) => { clearTimeout(timer); resolve({ code, stderr: err }); });
  });
}

export async function api(base, method, path, body, headers = {}) {
  const init = { method, headers: { ...headers } };
  if (body !== undefined) {
    init.headers['Content-Type'] = init.headers['Content-Type'] || 'application/json';
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(base + path, init);
  } catch (e) {
    // A pooled keep-alive connection the server closed at that moment (tests
    // with a short listen.timeout_s on a busy machine): a GET is safe to retry.
    if (method !== 'GET' && method !== 'HEAD') throw e;
    res = await fetch(base + path, init);
  }
  const text = await res.text();
  let json = null;
  try { json = JSON.parse(text); } catch { /* not JSON */ }
  // A served trial's image URLs are opaque (server/README.md, Identity-free stimuli on the wire):
  // the tests learn what it shows from the admin side, as an experimenter could, never from the
  // page's API.
  const m = method === 'GET' && res.status === 200 && path.match(/^\/api\/v1\/sessions\/([0-9a-f]{48})\/trial$/);
  if (m && json && json.trial) json.trial.stimuli = await trialTruth(base, m[1], json.trial.id);
  return { status: res.status, json, text, headers: res.headers };
}

// The stimulus ids a served trial shows, from GET /api/v1/admin/sessions/{s}/trials/{t}.
export async function trialTruth(base, session, trialId, token = TOKEN) {
  const res = await fetch(`${base}/api/v1/admin/sessions/${session}/trials/${trialId}`, { headers: { Authorization: 'Bearer ' + token } });
  if (res.status !== 200) throw new Error(`trial truth: ${res.status} ${await res.text()}`);
  return (await res.json()).stimuli;
}

export const admin = (base, path) => api(base, 'GET', path, undefined, { Authorization: 'Bearer ' + TOKEN });

// Stimulus id shown at each position ("s3"): the admin-side truth that api()
// attaches to every served trial (the image URLs name nothing).
export const shownIds = (trial) => {
  if (!trial.stimuli) throw new Error('trial without its admin-side truth (fetch it through api())');
  return trial.stimuli.slice();
};

// The right training answer: the two equal images.
export function trainingPair(trial) {
  const ids = shownIds(trial);
  for (let p = 0; p < 3; p++) for (let q = p + 1; q < 3; q++) if (ids[p] === ids[q]) return [p, q];
  throw new Error('no equal pair in a training trial');
}

// A consistent participant: picks the two stimuli with the smallest ids, wherever they are.
export function consistentPair(trial) {
  const ids = shownIds(trial).map((s) => Number(s.slice(1)));
  const order = [0, 1, 2].sort((a, b) => ids[a] - ids[b]);
  return [order[0], order[1]].sort();
}

export async function startSession(base, worker, extra = {}) {
  const r = await api(base, 'POST', '/api/v1/sessions', { worker_id: worker, ...extra });
  if (r.status !== 201) throw new Error(`session start: ${r.status} ${r.text}`);
  return r.json.session;
}

// Plays one session to its end. choose(trial) gives the pair for experiment
// trials; training is answered right unless trainingWrong. Waits delay+margin
// before every answer; with session, goes on with that session instead of
// starting one. Returns {outcome, trials: [...served trials]}.
export async function playSession(base, worker, { delayMs = 20, choose = consistentPair, trainingWrong = false, stopAfter = Infinity, session = null } = {}) {
  session ||= await startSession(base, worker);
  const trials = [];
  for (let step = 0; step < 1000; step++) {
    const t = await api(base, 'GET', `/api/v1/sessions/${session}/trial`);
    if (t.status !== 200) throw new Error(`trial: ${t.status} ${t.text}`);
    if (t.json.state === 'done') return { session, outcome: t.json.outcome, done: t.json, trials };
    if (trials.length >= stopAfter) return { session, outcome: null, trials };
    const trial = t.json.trial;
    trials.push(trial);
    let pair;
    if (trial.phase === 'training') {
      pair = trainingPair(trial);
      if (trainingWrong) pair = [0, 1, 2].filter((p) => !pair.includes(p)).concat(pair[0]).sort();
    } else {
      pair = choose(trial);
    }
    await sleep(delayMs + 15);
    const a = await api(base, 'POST', `/api/v1/sessions/${session}/answer`, { trial_id: trial.id, pair, rt_ms: delayMs + 15 });
    if (a.status !== 200) throw new Error(`answer: ${a.status} ${a.text}`);
  }
  throw new Error('session did not end');
}

export function parseCsv(text) {
  const lines = text.trim().split('\n');
  const header = lines[0].split(',');
  return lines.slice(1).filter(Boolean).map((l) => Object.fromEntries(l.split(',').map((v, i) => [header[i], v])));
}

// Runs `triad simulate url ...args` with the admin token; resolves {code, out
// (its JSON report), stderr}.  Exit code 1 (some worker failed) still reports.
export function simulate(url, args, { timeoutMs = 120000 } = {}) {
  return new Promise((resolve, reject) => {
    execFile(BIN, ['simulate', url, ...args], { timeout: timeoutMs, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => {
      if (err && err.code !== 1) return reject(new Error(`simulate: ${err.message} ${stderr}`));
      try { resolve({ code: err ? err.code : 0, out: JSON.parse(stdout), stderr }); } catch { reject(new Error(`simulate output: ${stdout} ${stderr}`)); }
    });
  });
}
