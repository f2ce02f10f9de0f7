// participant.test.mjs: the participant page (static/) in real headless Chromium
// against the real `triad serve` ($TRIAD_BIN), on a temporary config and database.
//
// Covers: the MTurk preview starts no session; consent and instructions; the
// choices stay disabled with a visible countdown for enable_after_ms after the
// images load; whole sessions (training + experiment) with clicks and with keys;
// a reload resumes the same trial; the completion screens; the MTurk submit form.
// Screenshots go to build/screenshots/ (desktop and phone).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const SHOTS = path.join(ROOT, 'build', 'screenshots');
const BIN = process.env.TRIAD_BIN;
const TOKEN = 'browser-test-admin-token-0123456789';
const DELAY_MS = 700; // > 0 so the disabled state is observable, small so the test is quick
const TRAINING = 3;
const TESTS = 4;
const VALIDATION = 1;
// Generous waits: the machine may be busy; nothing here measures speed.
const WAIT = 30000;
const DESKTOP = { width: 1280, height: 800 };
const PHONE = { width: 390, height: 844 };
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];

// Without a `serve` command (server branch not merged yet) there is nothing to test.
const hasServe = !!BIN && /\bserve\b/.test(spawnSync(BIN, ['--help'], { encoding: 'utf8' }).stdout || '');
const skip = hasServe ? false : 'TRIAD_BIN has no `serve` command';

let tmp, server, base, output = '';

const STIMULI = ['chrome', 'black-oxidized-steel', 'silver-paint', 'steel', 'aventurnine', 'nickel'];

function writeConfig() {
  const cfg = {
    name: 'browser-test',
    listen: { address: '127.0.0.1', port: 0 },
    database: path.join(tmp, 'test.db'),
    admin_token_env: 'TRIAD_ADMIN_TOKEN',
    static_dir: path.join(ROOT, 'static'),
    public_url: 'http://127.0.0.1:0',
    stimuli: STIMULI.map((id) => ({ id, image: `stimuli/merl-metals/${id}.png` })),
    training: [
      { stimuli: ['chrome', 'chrome', 'black-oxidized-steel'], pair: [0, 1] },
      { stimuli: ['silver-paint', 'steel', 'silver-paint'], pair: [0, 2] },
      { stimuli: ['aventurnine', 'nickel', 'nickel'], pair: [1, 2] },
    ],
    protocol: {
      delay_ms: DELAY_MS, training_trials: TRAINING, training_max_errors: 1, test_trials: TESTS,
      validation_trials: VALIDATION, validation_min_consistency: 0.8, assignment_timeout_s: 3600,
      allow_repeat_workers: false, completion_code: '',
      // The paper's rule: one repeat is too few for the fair rule to reject
      // anyone, and the page's rejected screen is what is tested here.
      screening: 'paper',
    },
    sampling: {
      batch_size: 20, responses_per_triplet: 3, max_iterations: 3, min_mean_info_gain: 1e-6,
      selector: 'random', lambda: 26, dimensions: 0, seed: 7,
    },
  };
  const file = path.join(tmp, 'config.json');
  fs.writeFileSync(file, JSON.stringify(cfg, null, 2));
  return file;
}

before(async () => {
  if (skip) return;
  tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-browser-'));
  fs.mkdirSync(SHOTS, { recursive: true });
  server = spawn(BIN, ['serve', writeConfig()], {
    env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN },
    stdio: ['ignore', 'pipe', 'pipe'],
  });
  base = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no listening line from triad serve:\n' + output)), WAIT);
    const onData = (chunk) => {
      output += chunk;
      const m = output.match(/https?:\/\/(?:127\.0\.0\.1|localhost|\[::1\]|0\.0\.0\.0):(\d+)/);
      if (m && Number(m[1]) > 0) {
        clearTimeout(timer);
        resolve(`http://127.0.0.1:${m[1]}/`);
      }
    };
    server.stdout.on('data', onData);
    server.stderr.on('data', onData);
    server.on('exit', (code) => { clearTimeout(timer); reject(new Error(`triad serve exited (${code}):\n${output}`)); });
  });
});

const contexts = [];

after(async () => {
  for (const c of contexts) await c.close().catch(() => {});
  if (server && server.exitCode === null) server.kill('SIGTERM');
  if (tmp) fs.rmSync(tmp, { recursive: true, force: true });
});

/* A fresh browser profile per participant, so storage never leaks between them. */
async function browser(viewport) {
  const dir = fs.mkdtempSync(path.join(tmp, 'profile-'));
  const context = await chromium.launchPersistentContext(dir, {
    executablePath: '/usr/bin/chromium', args: CHROMIUM_ARGS, headless: true, viewport,
  });
  contexts.push(context); // closed in after() too, should a test fail half-way
  context.setDefaultTimeout(WAIT);
  // Record every state of the trial screen as the page sets it, so the test can
  // check the delay without racing it: a MutationObserver sees each change.
  await context.addInitScript(() => {
    window.__trialLog = [];
    document.addEventListener('DOMContentLoaded', () => {
      const screen = document.getElementById('screen-trial');
      if (!screen) return; // not the participant page (e.g. the MTurk submit target)
      const snap = () => {
        const buttons = Array.from(screen.querySelectorAll('.choice'));
        window.__trialLog.push({
          t: performance.now(), id: screen.dataset.trialId, state: screen.dataset.state,
          disabled: buttons.map((b) => b.disabled), confirmDisabled: document.getElementById('confirm').disabled,
          countdownVisible: !document.getElementById('countdown').hidden && !screen.hidden,
          countdownText: document.getElementById('countdown-text').textContent,
        });
      };
      new MutationObserver(snap).observe(screen, { attributes: true, attributeFilter: ['data-state'] });
    });
  });
  const page = context.pages()[0] || (await context.newPage());
  const trials = new Map(); // trial id -> the trial as the server sent it
  page.on('response', async (res) => {
    if (/\/api\/v1\/sessions\/[^/]+\/trial$/.test(new URL(res.url()).pathname) && res.ok()) {
      try {
        const data = await res.json();
        if (data.trial) trials.set(String(data.trial.id), data.trial);
      } catch { /* page navigated away */ }
    }
  });
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  return { context, page, trials, errors };
}

const screenOf = (page) => page.evaluate(() => document.body.dataset.screen);
const shot = (page, name) => page.screenshot({ path: path.join(SHOTS, name + '.png'), fullPage: true });

async function waitScreen(page, name) {
  await page.waitForFunction((n) => document.body.dataset.screen === n, name, { timeout: WAIT });
}

/* Which positions to choose. Training triplets hold two copies of one image:
 * those are the answer. Otherwise a fixed rule by image (the two alphabetically
 * first), so a validation repeat in a new order gets the same stimuli. */
function choose(ids, { wrong = false } = {}) {
  const srcs = ids;
  for (let i = 0; i < 3; i++) {
    for (let j = i + 1; j < 3; j++) {
      if (srcs[i] === srcs[j]) return wrong ? [i, 3 - i - j] : [i, j];
    }
  }
  return [0, 1, 2].sort((a, b) => (srcs[a] < srcs[b] ? -1 : srcs[a] > srcs[b] ? 1 : 0)).slice(0, 2);
}

/* What a trial shows (stimulus ids by position), from the admin side: the
 * page's image URLs are opaque (server/README.md, Identity-free stimuli on
 * the wire). */
async function truthOf(srcs) {
  const m = (srcs[0] || '').match(/api\/v1\/sessions\/([0-9a-f]+)\/trials\/([0-9a-f]+)\/images\/\d$/);
  if (!m) return srcs;
  const res = await fetch(`${base}api/v1/admin/sessions/${m[1]}/trials/${m[2]}`, { headers: { Authorization: 'Bearer ' + TOKEN } });
  assert.equal(res.status, 200, 'trial truth from the admin API');
  return (await res.json()).stimuli;
}

async function currentTrial(page) {
  const t = await page.evaluate(() => {
    const s = document.getElementById('screen-trial');
    return {
      id: s.dataset.trialId, phase: s.dataset.phase, state: s.dataset.state,
      srcs: Array.from(s.querySelectorAll('.choice img'), (img) => img.getAttribute('src')),
      loaded: Array.from(s.querySelectorAll('.choice img'), (img) => img.complete && img.naturalWidth > 0),
      progress: document.getElementById('progress-label').textContent,
    };
  });
  t.ids = t.srcs.every(Boolean) ? await truthOf(t.srcs) : [];
  return t;
}

/* Checks, from the recorded states, that trial id was disabled with a visible
 * countdown after its images loaded and enabled no sooner than enable_after_ms. */
async function checkDelay(page, trials, id) {
  const log = (await page.evaluate(() => window.__trialLog)).filter((e) => e.id === id);
  const waiting = log.find((e) => e.state === 'waiting');
  const ready = log.find((e) => e.state === 'ready');
  const served = trials.get(id);
  assert.ok(served, `trial ${id} came from GET /trial`);
  assert.ok(ready, `trial ${id} became ready: ${JSON.stringify(log)}`);
  if (served.enable_after_ms > 0) {
    assert.ok(waiting, `trial ${id} went through the waiting state: ${JSON.stringify(log)}`);
    assert.deepEqual(waiting.disabled, [true, true, true], 'pictures disabled during the delay');
    assert.equal(waiting.confirmDisabled, true, 'confirm disabled during the delay');
    assert.ok(waiting.countdownVisible, 'countdown visible during the delay');
    assert.match(waiting.countdownText, /unlock in \d/);
    assert.ok(ready.t - waiting.t >= served.enable_after_ms - 20,
      `enabled after ${ready.t - waiting.t} ms, enable_after_ms ${served.enable_after_ms}`);
  }
  assert.deepEqual(ready.disabled, [false, false, false], 'pictures enabled after the delay');
  assert.equal(ready.countdownVisible, false, 'countdown gone after the delay');
}

/* Answers trials until the session is over. mode 'click' or 'keys'. wrongTraining:
 * how many training trials to answer wrongly. onTrial(n, trial) runs before each
 * answer (n counts from 0) and may return 'reloaded'. Returns the trials answered. */
async function fitsScreen(page) {
  const m = await page.evaluate(() => ({ doc: document.documentElement.scrollHeight, view: innerHeight,
    buttons: Array.from(document.querySelectorAll('#screen-trial .btn:not([hidden])'), (b) => b.getBoundingClientRect().bottom) }));
  assert.ok(m.doc <= m.view + 1 && m.buttons.every((y) => y <= m.view),
    `pictures and buttons on one screen, no scrolling: ${JSON.stringify(m)}`);
}

async function play(page, trials, { mode, wrongTraining = 0, onTrial, shotPrefix, fit = false, positional = false }) {
  const answered = [];
  let wrong = 0;
  for (let n = 0; n < 50; n++) {
    // One evaluation decides, so the screen cannot change between test and use.
    const screen = await (await page.waitForFunction(() => {
      const s = document.body.dataset.screen;
      const ok = s === 'done' || s === 'error' || s === 'interlude' ||
        (s === 'trial' && document.getElementById('screen-trial').dataset.state === 'ready');
      return ok ? s : false;
    }, null, { timeout: WAIT })).jsonValue();
    if (screen === 'done') return answered;
    if (screen === 'error') throw new Error('error screen: ' + (await page.textContent('#error-text')));
    if (screen === 'interlude') {
      if (shotPrefix) await shot(page, shotPrefix + '-interlude');
      if (mode === 'keys') await page.keyboard.press('Enter');
      else await page.click('#interlude-next');
      await page.waitForFunction(() => document.body.dataset.screen !== 'interlude');
      n--;
      continue;
    }
    let t = await currentTrial(page);
    if (onTrial && (await onTrial(answered.length, t)) === 'reloaded') {
      n--;
      continue;
    }
    assert.deepEqual(t.loaded, [true, true, true], 'all three pictures loaded');
    await checkDelay(page, trials, t.id);
    const bad = t.phase === 'training' && wrong < wrongTraining;
    // positional: always the first two positions in the experiment, which a
    // validation repeat (images in a new order) exposes as inconsistent.
    const pick = positional && t.phase === 'experiment' ? [0, 1] : choose(t.ids, { wrong: bad });
    if (bad) wrong++;
    if (mode === 'keys') {
      for (const p of pick) await page.keyboard.press(String(p + 1));
    } else {
      for (const p of pick) await page.click(`#choices .choice[data-pos="${p}"]`);
    }
    const pressed = await page.$$eval('#choices .choice', (bs) => bs.map((b) => b.getAttribute('aria-pressed')));
    assert.deepEqual(pressed, [0, 1, 2].map((i) => String(pick.includes(i))), 'selection shown with aria-pressed');
    assert.equal(await page.isEnabled('#confirm'), true, 'confirm enabled with two selected');
    if (shotPrefix && answered.length === 0) await shot(page, shotPrefix + '-trial-selected');
    if (fit) await fitsScreen(page);
    if (mode === 'keys') await page.keyboard.press('Enter');
    else await page.click('#confirm');
    answered.push({ ...t, pick });
    await page.waitForFunction((id) => {
      const s = document.getElementById('screen-trial');
      return document.body.dataset.screen !== 'trial' || s.dataset.trialId !== id || s.dataset.state === 'feedback';
    }, t.id, { timeout: WAIT });
    if ((await screenOf(page)) === 'trial' && (await page.getAttribute('#screen-trial', 'data-state')) === 'feedback') {
      const text = await page.textContent('#feedback-text');
      if (fit) await fitsScreen(page);
      if (bad) assert.match(text, /not quite/i);
      else assert.match(text, /correct/i);
      if (shotPrefix && (bad || answered.length === 1)) await shot(page, `${shotPrefix}-feedback-${bad ? 'wrong' : 'correct'}`);
      if (mode === 'keys') await page.keyboard.press('Enter');
      else await page.click('#feedback-next');
    }
  }
  throw new Error('session did not end');
}

test('MTurk preview shows an example and starts no session', { skip, timeout: 240000 }, async () => {
  for (const [name, viewport] of [['desktop', DESKTOP], ['phone', PHONE]]) {
    const { context, page, errors } = await browser(viewport);
    const apiCalls = [];
    page.on('request', (r) => { if (r.url().includes('/api/')) apiCalls.push(r.method() + ' ' + r.url()); });
    await page.goto(base + '?assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE&hitId=HPREVIEW&turkSubmitTo=' +
      encodeURIComponent('https://workersandbox.mturk.com'));
    await waitScreen(page, 'preview');
    await page.waitForFunction(() => Array.from(document.querySelectorAll('#preview-choices img'))
      .every((i) => i.complete && i.naturalWidth > 0) && document.querySelectorAll('#preview-choices img').length === 3);
    assert.match(await page.textContent('#screen-preview'), /Accept the HIT/);
    assert.equal(await page.isVisible('#consent-yes'), false);
    await shot(page, name + '-preview');
    await context.close();
    assert.deepEqual(apiCalls.map((c) => c.replace(/\?.*$/, '')), ['GET ' + base + 'api/v1/study'],
      'the preview reads the study and starts nothing');
    assert.deepEqual(errors, []);
  }
  const res = await fetch(base + 'api/v1/admin/participants', { headers: { Authorization: 'Bearer ' + TOKEN } });
  assert.equal(res.status, 200);
  assert.doesNotMatch(await res.text(), /HPREVIEW/, 'no session for the preview');
});

test('MTurk worker: consent, delay, clicks, reload resumes, submit form', { skip, timeout: 240000 }, async () => {
  const { context, page, trials, errors } = await browser(DESKTOP);
  const submitTo = base + 'fake-mturk';
  const posted = [];
  await page.route('**/fake-mturk/mturk/externalSubmit', async (route) => {
    posted.push({ url: route.request().url(), method: route.request().method(), body: route.request().postData() });
    await route.fulfill({ status: 200, contentType: 'text/html', body: '<p id="mturk-ok">submitted</p>' });
  });
  const url = base + '?workerId=WCLICK&assignmentId=ACLICK&hitId=HCLICK&turkSubmitTo=' + encodeURIComponent(submitTo);
  await page.goto(url);
  await waitScreen(page, 'consent');
  await shot(page, 'desktop-consent');
  await page.click('#consent-yes');
  await waitScreen(page, 'instructions');
  await shot(page, 'desktop-instructions');
  await page.click('#start');

  // The first trial: screenshot its disabled state if we catch it (checkDelay checks the recorded states anyway).
  await page.waitForFunction(() => ['waiting', 'ready'].includes(document.getElementById('screen-trial').dataset.state));
  if ((await page.getAttribute('#screen-trial', 'data-state')) === 'waiting') await shot(page, 'desktop-trial-waiting');

  let reloadedAt = null;
  const answered = await play(page, trials, {
    mode: 'click',
    shotPrefix: 'desktop',
    onTrial: async (n, t) => {
      if (n !== TRAINING + 1 || reloadedAt) return;
      // A reload in the middle of the experiment resumes the same trial, same images.
      reloadedAt = t;
      await page.reload();
      await page.waitForFunction(() => document.getElementById('screen-trial').dataset.state === 'ready', null, { timeout: WAIT });
      const again = await currentTrial(page);
      assert.equal(again.id, t.id, 'same trial after reload');
      assert.deepEqual(again.srcs, t.srcs, 'same images in the same positions after reload');
      assert.equal(again.phase, 'experiment');
      return 'reloaded';
    },
  });
  assert.ok(reloadedAt, 'reloaded once');
  assert.equal(answered.length, TRAINING + TESTS + VALIDATION);
  assert.deepEqual(answered.map((t) => t.phase), [...Array(TRAINING).fill('training'), ...Array(TESTS + VALIDATION).fill('experiment')]);
  assert.equal(new Set(answered.map((t) => t.id)).size, answered.length, 'every trial once');
  assert.match(answered[0].progress, new RegExp(`1 of ${TRAINING}`));

  await waitScreen(page, 'done');
  assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'accepted');
  assert.equal(await page.isVisible('#mturk-form'), true);
  assert.equal(await page.isVisible('#done-code'), false);
  const action = await page.$eval('#mturk-form', (f) => f.action);
  assert.equal(action, submitTo + '/mturk/externalSubmit');
  await shot(page, 'desktop-done-mturk');
  await page.click('#mturk-submit');
  await page.waitForSelector('#mturk-ok');
  assert.equal(posted.length, 1);
  assert.equal(posted[0].method, 'POST');
  const form = new URLSearchParams(posted[0].body);
  assert.equal(form.get('assignmentId'), 'ACLICK');
  assert.equal(form.get('outcome'), 'accepted');

  // Coming back after the end shows the completion screen again, not a new session.
  await page.goto(url);
  await waitScreen(page, 'done');
  assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'accepted');
  assert.deepEqual(errors, []);
  await context.close();

  // The same worker in a fresh browser is refused (allow_repeat_workers false),
  // before reading the consent.
  const second = await browser(DESKTOP);
  await second.page.goto(base + '?workerId=WCLICK&assignmentId=AOTHER&hitId=HCLICK&turkSubmitTo=' + encodeURIComponent(submitTo));
  await waitScreen(second.page, 'error');
  assert.match(await second.page.textContent('#error-text'), /already taken part/);
  assert.equal(await second.page.isVisible('#error-retry'), false, 'no "Try again" for a final refusal');
  await shot(second.page, 'desktop-repeat-worker');
  await second.context.close();
});

test('Prolific participant on a phone, keys only: completion code', { skip, timeout: 240000 }, async () => {
  const { context, page, trials, errors } = await browser(PHONE);
  await page.goto(base + '?PROLIFIC_PID=PKEYS&STUDY_ID=SKEYS&SESSION_ID=XKEYS');
  await waitScreen(page, 'consent');
  await shot(page, 'phone-consent');
  await page.click('#consent-yes');
  await waitScreen(page, 'instructions');
  await shot(page, 'phone-instructions');
  await page.click('#start');
  await page.waitForFunction(() => ['waiting', 'ready'].includes(document.getElementById('screen-trial').dataset.state));
  if ((await page.getAttribute('#screen-trial', 'data-state')) === 'waiting') await shot(page, 'phone-trial-waiting');

  // Stacked on a phone: the pictures are one above the other and all on screen.
  await page.waitForFunction(() => document.getElementById('screen-trial').dataset.state === 'ready', null, { timeout: WAIT });
  const boxes = await page.$$eval('#choices .choice', (bs) => bs.map((b) => b.getBoundingClientRect().toJSON()));
  assert.ok(boxes[0].bottom <= boxes[1].top && boxes[1].bottom <= boxes[2].top, 'stacked vertically');
  assert.ok(boxes.every((b) => b.left >= 0 && b.right <= PHONE.width && b.width >= 100), 'inside the screen, not tiny');
  await fitsScreen(page);

  // Keys: 1 then 2 then 3 keeps the last two; pressing again deselects.
  await page.keyboard.press('1');
  await page.keyboard.press('2');
  await page.keyboard.press('3');
  assert.deepEqual(await page.$$eval('#choices .choice', (bs) => bs.map((b) => b.getAttribute('aria-pressed'))), ['false', 'true', 'true']);
  await page.keyboard.press('3');
  assert.equal(await page.isEnabled('#confirm'), false, 'one selected: cannot confirm');
  await page.keyboard.press('Escape');

  const answered = await play(page, trials, { mode: 'keys', shotPrefix: 'phone', fit: true });
  assert.equal(answered.length, TRAINING + TESTS + VALIDATION);
  await waitScreen(page, 'done');
  assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'accepted');
  const code = (await page.textContent('#done-code-value')).trim();
  assert.ok(code.length >= 4, 'a completion code is shown: ' + code);
  assert.equal(await page.isVisible('#mturk-form'), false);
  assert.equal(await page.getAttribute('#done-prolific-link', 'href'),
    'https://app.prolific.com/submissions/complete?cc=' + encodeURIComponent(code));
  await shot(page, 'phone-done');
  assert.deepEqual(errors, []);
  await context.close();
});

test('too many wrong practice answers end on the completion screen', { skip, timeout: 240000 }, async () => {
  const { context, page, trials, errors } = await browser(DESKTOP);
  await page.goto(base + '?worker_id=WWRONG');
  await waitScreen(page, 'consent');
  await page.click('#consent-yes');
  await page.click('#start');
  const answered = await play(page, trials, { mode: 'click', wrongTraining: 2, shotPrefix: 'desktop-wrong' });
  assert.equal(answered.length, 2, 'rejected after the second wrong answer (training_max_errors 1)');
  assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'rejected_training');
  assert.match(await page.textContent('#done-text'), /practice/);
  assert.ok((await page.textContent('#done-code-value')).trim().length > 0, 'a code even when rejected');
  await shot(page, 'desktop-done-rejected');
  assert.deepEqual(errors, []);
  await context.close();
});

test('the page rides out network failures, too_early and an answer from another tab', { skip, timeout: 240000 }, async () => {
  const { context, page, trials, errors } = await browser(DESKTOP);
  const answers = []; // what reached the server
  let failNext = ['abort', 'too_early']; // the first answer POST is cut, the retry refused as too early
  let failTrialGet = 1; // and one GET /trial fails with a 503
  await page.route('**/api/v1/sessions/*/answer', async (route) => {
    const what = failNext.shift();
    if (what === 'abort') return route.abort('connectionreset');
    if (what === 'too_early') {
      return route.fulfill({ status: 425, contentType: 'application/json',
        body: JSON.stringify({ error: { code: 'too_early', message: 'the answer came before the minimum viewing time' } }) });
    }
    answers.push(JSON.parse(route.request().postData()));
    return route.continue();
  });
  await page.route('**/api/v1/sessions/*/trial', async (route) => {
    if (answers.length === 1 && failTrialGet > 0) {
      failTrialGet--;
      return route.fulfill({ status: 503, contentType: 'application/json',
        body: JSON.stringify({ error: { code: 'unavailable', message: 'the service is not ready' } }) });
    }
    return route.continue();
  });
  await page.goto(base + '?worker_id=WFLAKY');
  await waitScreen(page, 'consent');
  await page.click('#consent-yes');
  await page.click('#start');

  // Trial 1: the answer survives a reset connection and a too_early reply.
  await page.waitForSelector('#screen-trial[data-state="ready"]');
  let t = await currentTrial(page);
  for (const p of choose(t.ids)) await page.click(`#choices .choice[data-pos="${p}"]`);
  await page.click('#confirm');
  await page.waitForSelector('#screen-trial[data-state="feedback"]', { timeout: WAIT });
  assert.match(await page.textContent('#feedback-text'), /correct/i);
  assert.equal(answers.length, 1, 'the answer reached the server once the network was back');
  assert.equal(answers[0].trial_id, t.id);
  await page.click('#feedback-next'); // its GET /trial fails once with 503, then succeeds

  // Trial 2: answered meanwhile "in another tab" (straight to the API); the
  // page's different answer is refused with 409 and the page moves on.
  await page.waitForSelector('#screen-trial[data-state="ready"]');
  t = await currentTrial(page);
  assert.notEqual(t.id, answers[0].trial_id);
  const session = await page.evaluate(() => {
    for (let i = 0; i < localStorage.length; i++) {
      const k = localStorage.key(i);
      if (k.startsWith('triad:session:')) return localStorage.getItem(k);
    }
    return null;
  });
  assert.ok(session, 'the session id is kept in localStorage');
  const pick = choose(t.ids);
  const res = await fetch(`${base}api/v1/sessions/${session}/answer`, {
    method: 'POST', headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ trial_id: t.id, pair: pick, rt_ms: 1234 }),
  });
  assert.equal(res.status, 200, await res.text());
  const wrongPick = choose(t.ids, { wrong: true });
  for (const p of wrongPick) await page.click(`#choices .choice[data-pos="${p}"]`);
  await page.click('#confirm');
  await page.waitForFunction((id) => {
    const s = document.getElementById('screen-trial');
    return s.dataset.trialId !== id && s.dataset.state === 'ready';
  }, t.id, { timeout: WAIT });
  assert.equal(failNext.length, 0, 'the reset and the too_early reply happened');
  assert.equal(failTrialGet, 0, 'the 503 on GET /trial happened');
  assert.equal((await currentTrial(page)).phase, 'training', 'now on practice 3');
  assert.match((await currentTrial(page)).progress, /3 of 3/);
  assert.deepEqual(errors, []);
  await context.close();
});

test('inconsistent repeats end on the rejected_validation completion screen', { skip, timeout: 240000 }, async () => {
  const { context, page, trials, errors } = await browser(DESKTOP);
  await page.goto(base + '?worker_id=WPOSITIONAL');
  await waitScreen(page, 'consent');
  await page.click('#consent-yes');
  await page.click('#start');
  const answered = await play(page, trials, { mode: 'click', positional: true });
  assert.equal(answered.length, TRAINING + TESTS + VALIDATION);
  assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'rejected_validation');
  assert.match(await page.textContent('#done-text'), /repeated questions/);
  assert.deepEqual(errors, []);
  await context.close();
});
