// first_study.test.mjs: what a researcher meets running their first study
// from `triad init`: options in any order, the MTurk question from the config,
// a port in use that must fail before the database is touched, and the
// missing pieces (Prolific codes, consent placeholders, contact) stated at
// start-up and on the dashboard.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { connect, createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { startServer, runFailing, admin, api, startSession, simulate, BIN, makeExperiment } from './helpers.mjs';
import { writeStimulus } from './png.mjs';

const STATIC = fileURLToPath(new URL('../../static', import.meta.url));

function images(dir, n) {
  mkdirSync(dir, { recursive: true });
  return Array.from({ length: n }, (_, i) => {
    const f = join(dir, `img-${i}.png`);
    writeStimulus(f, i, n, 32);
    return f;
  });
}

// A study folder from `triad init`, made serveable in a test (token, free port).
function initStudy(tmp, extraArgs = []) {
  const dir = join(tmp, 'study');
  const r = spawnSync(BIN, ['init', dir, '--static', STATIC, '--stimuli', ...images(join(tmp, 'src'), 6), ...extraArgs], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  const config = join(dir, 'config.json');
  const cfg = JSON.parse(readFileSync(config, 'utf8'));
  Object.assign(cfg, { admin_token_env: 'TRIAD_TEST_TOKEN', listen: { address: '127.0.0.1', port: 0 } });
  writeFileSync(config, JSON.stringify(cfg, null, 2));
  return { dir, config, cfg };
}

test('triad init takes its options in any order, also after --stimuli', () => {
  const tmp = mkdtempSync(join(tmpdir(), 'triad-first-'));
  try {
    const src = images(join(tmp, 'src'), 4);
    const r = spawnSync(BIN, ['init', join(tmp, 'a'), '--stimuli', ...src, '--color', '--static', STATIC, '--title', 'After'], { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stdout, /4 colour stimuli/);
    assert.equal(JSON.parse(readFileSync(join(tmp, 'a', 'config.json'), 'utf8')).study.title, 'After');
    const bad = spawnSync(BIN, ['init', join(tmp, 'b'), '--stimuli', ...src, '--colr'], { encoding: 'utf8' });
    assert.equal(bad.status, 2);
    assert.match(bad.stderr, /unknown option '--colr'/);
    assert.equal(existsSync(join(tmp, 'b')), false);
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});

test('triad mturk question --config uses the study\'s public_url and entry key', () => {
  const tmp = mkdtempSync(join(tmpdir(), 'triad-first-'));
  try {
    const { config, cfg } = initStudy(tmp);
    let r = spawnSync(BIN, ['mturk', 'question', '--config', config], { encoding: 'utf8' });
    assert.equal(r.status, 1);
    assert.match(r.stderr, /public_url is not set/);
    writeFileSync(config, JSON.stringify({ ...cfg, public_url: 'https://study.example.org', access: { entry_key: 'k3y' } }, null, 2));
    r = spawnSync(BIN, ['mturk', 'question', '--config', config, '--frame-height', '0'], { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stdout, /<ExternalURL>https:\/\/study\.example\.org\/\?key=k3y<\/ExternalURL>/);
    assert.match(r.stdout, /<FrameHeight>0<\/FrameHeight>/);
    r = spawnSync(BIN, ['mturk', 'question', '--config', config, '--url', 'https://x.org/'], { encoding: 'utf8' });
    assert.equal(r.status, 2);
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});

test('a port in use fails with its number, before the database is created', async () => {
  const exp = makeExperiment();
  const blocker = createServer();
  await new Promise((r) => blocker.listen(0, '127.0.0.1', r));
  const port = blocker.address().port;
  try {
    writeFileSync(exp.config, JSON.stringify({ ...exp.cfg, listen: { address: '127.0.0.1', port } }, null, 2));
    const bad = await runFailing(exp.config);
    assert.equal(bad.code, 1);
    assert.match(bad.stderr, new RegExp(`cannot listen on 127\\.0\\.0\\.1 port ${port}: Address already in use`));
    assert.doesNotMatch(bad.stderr, /port 0\b/);
    assert.equal(existsSync(exp.db), false, 'no database was created');
  } finally {
    blocker.close();
    exp.cleanup();
  }
});

test('serve states what a fresh init study lacks, at start and on the dashboard, until it is fixed', { timeout: 60000 }, async () => {
  const tmp = mkdtempSync(join(tmpdir(), 'triad-first-'));
  try {
    const { dir, config, cfg } = initStudy(tmp);
    let srv = await startServer(config);
    try {
      const err = srv.stderr();
      assert.match(err, /NOT READY FOR PARTICIPANTS: prolific: completed_code, screened_out_code, failure_code empty/);
      assert.match(err, /consent\.html still holds the placeholder "\[what the study is about/);
      assert.match(err, /study\.contact is empty/);
      const st = await admin(srv.url, '/api/v1/admin/status');
      assert.equal(st.status, 200);
      assert.equal(st.json.not_ready.length, 3);
      assert.match(st.json.not_ready[0], /Prolific cannot recognise/);
    } finally {
      await srv.stop();
    }
    writeFileSync(join(dir, 'consent.html'), '<!-- [bracketed] parts in a comment are fine -->\n<p>Paid 2 GBP by the Example Institute.</p>\n');
    writeFileSync(config, JSON.stringify({
      ...cfg,
      study: { ...cfg.study, contact: 'Dr. Example, study@example.org' },
      prolific: { completed_code: 'C1', screened_out_code: 'S1', failure_code: 'F1' },
    }, null, 2));
    srv = await startServer(config);
    try {
      assert.doesNotMatch(srv.stderr(), /NOT READY/);
      assert.deepEqual((await admin(srv.url, '/api/v1/admin/status')).json.not_ready, []);
    } finally {
      await srv.stop();
    }
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});

test('an idle keep-alive close is not a warning; a request stalled mid-way is', { timeout: 60000 }, async () => {
  const exp = makeExperiment({ extra: { listen: { address: '127.0.0.1', port: 0, timeout_s: 30, request_timeout_s: 1 } } });
  const srv = await startServer(exp.config);
  const started = Date.now();
  try {
    const { port, hostname } = new URL(srv.url);
    const open = (send) => new Promise((resolve) => {
      const s = connect(+port, hostname, () => { if (send) s.write(send); });
      s.on('error', () => {});
      s.on('close', () => resolve(Date.now()));
    });
    // Three idle connections (a browser's spare keep-alive sockets), one that
    // sent half a request line and stalled.
    const closes = await Promise.all([open(), open(), open(), open('GET /api/v1/study HT')]);
    for (const t of closes) assert.ok(t - started < 5000, 'closed at the deadline');
    // The summary line comes at most every 10 s.
    while (Date.now() - started < 11500 && !/closed \d+ connections/.test(srv.stderr())) await new Promise((r) => setTimeout(r, 200));
    assert.match(srv.stderr(), /closed 1 connections whose request did not arrive within the 1 s request deadline/);
    const st = await admin(srv.url, '/api/v1/admin/status');
    const warnings = st.json.server_log.recent.filter((e) => /connections/.test(e.message));
    assert.equal(warnings.length, 1);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('image caching is as server/README.md says: a trial\'s images private, the page\'s public', { timeout: 30000 }, async () => {
  const exp = makeExperiment();
  const srv = await startServer(exp.config);
  try {
    const readme = readFileSync(fileURLToPath(new URL('../../server/README.md', import.meta.url)), 'utf8');
    const session = await startSession(srv.url, 'CACHE1');
    const t = await api(srv.url, 'GET', `/api/v1/sessions/${session}/trial`);
    const img = await fetch(`${srv.url}/${t.json.trial.images[0]}`);
    assert.equal(img.status, 200);
    const trialCc = img.headers.get('cache-control');
    assert.equal(trialCc, 'private, max-age=86400');
    const stat = await fetch(`${srv.url}/img/s0.png`);
    assert.equal(stat.status, 200);
    const staticCc = stat.headers.get('cache-control');
    assert.equal(staticCc, 'public, max-age=3600');
    const headers = readme.slice(readme.indexOf('**Headers.**'), readme.indexOf('**Headers.**') + 800);
    assert.ok(headers.includes(`a trial's images, whose URLs are one session's: \`${trialCc}\``), headers);
    assert.ok(headers.includes(`\`/study/\`: \`${staticCc}\``), headers);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('triad simulate: a re-run is a new crowd; a known worker id is reported resumed, not accepted', { timeout: 120000 }, async () => {
  const exp = makeExperiment({ n: 8, sampling: { batch_size: 56, responses_per_triplet: 5, max_iterations: 1 } });
  const srv = await startServer(exp.config);
  try {
    const args = ['--workers', '2', '--type', 'random', '--quiet'];
    const first = await simulate(srv.url, args);
    assert.equal(first.out.outcomes.accepted + first.out.outcomes.rejected_training + first.out.outcomes.rejected_validation, 2);
    const again = await simulate(srv.url, args); // the same default seed
    assert.equal(again.out.sessions, 2, JSON.stringify(again.out));
    assert.equal(again.out.resumed, 0);
    assert.ok(again.out.answers > 0, 'the second crowd answered');
    const fixed = ['--prefix', 'FIX', ...args];
    await simulate(srv.url, fixed);
    const rerun = await simulate(srv.url, fixed);
    assert.deepEqual([rerun.out.sessions, rerun.out.resumed, rerun.out.already_done, rerun.out.answers], [0, 2, 2, 0]);
    assert.equal(rerun.out.outcomes.accepted, 0, 'no accepted session with 0 answers');
    assert.match(rerun.stderr, /2 worker ids already had a session/);
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});

test('a figure that does not exist yet says what it waits for, in a researcher\'s words', { timeout: 30000 }, async () => {
  const exp = makeExperiment();
  const srv = await startServer(exp.config);
  try {
    for (const [kind, text] of [['embedding', /^No embedding yet: the first is fitted when batch 1 completes/],
      ['cv', /^No λ cross-validation yet: .*sampling\.final_cv/], ['convergence', /^No convergence figure yet/]]) {
      const r = await admin(srv.url, `/api/v1/admin/figures/${kind}.png`);
      assert.equal(r.status, 404, kind);
      assert.match(r.json.error.message, text, kind);
      assert.doesNotMatch(r.json.error.message, /JSON|figure:/, kind);
    }
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
