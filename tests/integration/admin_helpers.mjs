// admin_helpers.mjs: shared by the admin integration and browser tests.
// Builds a small experiment (generated gray PNG stimuli, a copy of static/),
// starts the real `triad serve` on a free port with a temporary database,
// and plays whole sessions over the HTTP API like a participant would.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import zlib from 'node:zlib';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
export const repo = path.resolve(here, '..', '..');
export const TOKEN = 'admin-test-token-0123456789abcdef';

// ---- a tiny PNG writer (8-bit gray), so the tests need no image files ----
const crcTable = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(buf) {
  let c = 0xffffffff;
  for (const b of buf) c = crcTable[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}
function chunk(type, data) {
  const len = Buffer.alloc(4); len.writeUInt32BE(data.length);
  const td = Buffer.concat([Buffer.from(type, 'ascii'), data]);
  const crc = Buffer.alloc(4); crc.writeUInt32BE(crc32(td));
  return Buffer.concat([len, td, crc]);
}
export function grayPng(size, shade) {
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(size, 0); ihdr.writeUInt32BE(size, 4);
  ihdr[8] = 8; ihdr[9] = 0; // 8-bit grayscale
  const raw = Buffer.alloc((size + 1) * size);
  for (let y = 0; y < size; y++) {
    raw[y * (size + 1)] = 0;
    for (let x = 0; x < size; x++) // a disc on a dark ground, like a material sphere
      raw[y * (size + 1) + 1 + x] = (x - size / 2) ** 2 + (y - size / 2) ** 2 < (size / 2.5) ** 2 ? shade : 20;
  }
  return Buffer.concat([Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]), chunk('IHDR', ihdr),
    chunk('IDAT', zlib.deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]);
}

// ---- the experiment ----
export const STIMULI = ['s0', 's1', 's2', 's3', 's4', 's5'];

export function makeExperiment(overrides = {}) {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-admin-'));
  const stat = path.join(dir, 'static');
  fs.cpSync(path.join(repo, 'static'), stat, { recursive: true, dereference: true });
  fs.mkdirSync(path.join(stat, 'stimuli', 'test'), { recursive: true });
  STIMULI.forEach((id, i) => fs.writeFileSync(path.join(stat, 'stimuli', 'test', id + '.png'), grayPng(48, 60 + 35 * i)));
  const training = [];
  for (let i = 0; i < 4; i++) { // two copies of one stimulus and a different one
    const a = STIMULI[i], b = STIMULI[(i + 3) % 6];
    training.push(i % 2 ? { stimuli: [b, a, a], pair: [1, 2] } : { stimuli: [a, a, b], pair: [0, 1] });
  }
  const cfg = {
    name: 'admin-test',
    listen: { address: '127.0.0.1', port: 0 },
    database: path.join(dir, 'test.db'),
    admin_token_env: 'TRIAD_TEST_ADMIN_TOKEN',
    static_dir: stat,
    public_url: '',
    stimuli: STIMULI.map((id) => ({ id, image: 'stimuli/test/' + id + '.png' })),
    training,
    protocol: {
      delay_ms: 15, training_trials: 4, training_max_errors: 1, test_trials: 6,
      validation_trials: 2, validation_min_consistency: 0.5, assignment_timeout_s: 3600,
      allow_repeat_workers: false, completion_code: '',
      // The paper's rule: sessions of 6 test trials and 2 repeats are too
      // short for the fair rule to reject anyone (server/README.md "Screening").
      screening: 'paper',
    },
    sampling: {
      batch_size: 10, responses_per_triplet: 2, max_iterations: 3, min_mean_info_gain: 1e-6,
      selector: 'random', lambda: 1, dimensions: 2, seed: 7,
      // No early start: batch 1 stays without a fit until it completes.
      early_start: 0,
    },
  };
  for (const [k, v] of Object.entries(overrides))
    cfg[k] = typeof v === 'object' && !Array.isArray(v) && v ? { ...cfg[k], ...v } : v;
  const cfgPath = path.join(dir, 'config.json');
  fs.writeFileSync(cfgPath, JSON.stringify(cfg, null, 2));
  return { dir, cfgPath, cfg, cleanup: () => fs.rmSync(dir, { recursive: true, force: true }) };
}

// ---- the server ----
export async function startServer(cfgPath, env = {}) {
  const bin = process.env.TRIAD_BIN || path.join(repo, 'build', 'triad');
  const child = spawn(bin, ['serve', cfgPath], {
    env: { ...process.env, TRIAD_TEST_ADMIN_TOKEN: TOKEN, ...env },
    stdio: ['ignore', 'pipe', 'pipe'],
  });
  let out = '', err = '';
  child.stdout.on('data', (d) => { out += d; });
  child.stderr.on('data', (d) => { err += d; });
  const base = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('server did not start:\n' + out + err)), 10000);
    const look = () => {
      const m = /listening on (http:\/\/[0-9.]+:\d+)/.exec(out + err);
      if (m) { clearTimeout(timer); resolve(m[1]); }
    };
    child.stdout.on('data', look); child.stderr.on('data', look);
    child.on('exit', (code) => { clearTimeout(timer); reject(new Error('server exited ' + code + ':\n' + out + err)); });
  });
  const srv = {
    base, child, stopping: false,
    logs: () => out + err,
    stop: () => new Promise((resolve) => {
      srv.stopping = true;
      if (child.exitCode !== null || child.signalCode !== null) return resolve();
      child.once('exit', resolve);
      child.kill('SIGTERM');
    }),
  };
  // A server that goes away on its own makes every later request fail: say why.
  child.on('exit', (code, sig) => {
    if (!srv.stopping) console.error('triad serve exited by itself: code ' + code + ', signal ' + sig + '\n' + (out + err).slice(-3000));
  });
  return srv;
}

export function admin(base, p, token = TOKEN) {
  return fetch(base + '/api/v1/admin/' + p, { headers: token == null ? {} : { Authorization: 'Bearer ' + token } });
}

// ---- participants ----
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function call(base, method, p, body) {
  const r = await fetch(base + p, {
    method, headers: body ? { 'Content-Type': 'application/json' } : {},
    body: body ? JSON.stringify(body) : undefined,
  });
  const j = await r.json();
  if (!r.ok) throw new Error(method + ' ' + p + ' -> ' + r.status + ' ' + JSON.stringify(j));
  return j;
}

// Plays one whole session. kind: 'good' (passes everything), 'bad_training'
// (gets every training trial wrong), 'inconsistent' (answers each repeated
// triplet differently from the first time), 'quit' (stops after `quitAfter`
// answers). Training is answered from the images: the two copies are the pair.
export async function playSession(base, workerId, kind = 'good', opts = {}) {
  const s = await call(base, 'POST', '/api/v1/sessions', {
    worker_id: workerId, assignment_id: opts.assignment_id || 'ASG-' + workerId,
    hit_id: opts.hit_id || 'HIT-1', turk_submit_to: 'https://workersandbox.mturk.com',
  });
  const seen = new Map(); // sorted image set -> the pair (as image URLs) chosen first
  let answers = 0;
  for (;;) {
    const t = await call(base, 'GET', '/api/v1/sessions/' + s.session + '/trial');
    if (!t.trial) return { session: s.session, outcome: t.outcome, reply: t };
    if (kind === 'quit' && answers >= (opts.quitAfter || 0)) return { session: s.session, outcome: null };
    // What the trial shows, from the admin side (the image URLs are opaque).
    const truth = await (await admin(base, 'sessions/' + s.session + '/trials/' + t.trial.id)).json();
    const imgs = truth.stimuli;
    await sleep((t.trial.enable_after_ms || 0) + 5);
    let pair;
    if (t.trial.phase === 'training') {
      const same = [[0, 1], [0, 2], [1, 2]].find(([p, q]) => imgs[p] === imgs[q]) || [0, 1];
      pair = kind === 'bad_training' ? [0, 1, 2].filter((k) => k !== same[0]).slice(0, 2) : same;
      if (kind === 'bad_training' && imgs[pair[0]] === imgs[pair[1]]) pair = [same[0] === 0 ? 1 : 0, 2];
    } else {
      const key = [...imgs].sort().join('|');
      const byUrl = [...imgs].sort().slice(0, 2); // consistent: the two smallest URLs
      let want = byUrl;
      if (kind === 'inconsistent' && seen.has(key)) want = [...imgs].sort().slice(1, 3);
      if (!seen.has(key)) seen.set(key, want);
      pair = want.map((u) => imgs.indexOf(u)).sort();
    }
    await call(base, 'POST', '/api/v1/sessions/' + s.session + '/answer', { trial_id: t.trial.id, pair, rt_ms: 1234 });
    answers++;
  }
}

export function parseCsv(text) {
  const rows = [];
  let row = [], field = '', q = false;
  for (let i = 0; i < text.length; i++) {
    const c = text[i];
    if (q) {
      if (c === '"' && text[i + 1] === '"') { field += '"'; i++; } else if (c === '"') q = false; else field += c;
    } else if (c === '"') q = true;
    else if (c === ',') { row.push(field); field = ''; }
    else if (c === '\n' || c === '\r') {
      if (c === '\r' && text[i + 1] === '\n') i++;
      row.push(field); rows.push(row); row = []; field = '';
    } else field += c;
  }
  if (field !== '' || row.length) { row.push(field); rows.push(row); }
  const [header, ...body] = rows;
  return { header, rows: body.map((r) => Object.fromEntries(header.map((h, i) => [h, r[i]]))) };
}
