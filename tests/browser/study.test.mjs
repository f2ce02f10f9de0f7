// study.test.mjs: a researcher's own study in headless Chromium
// (config/README.md): a folder made by `triad init` from generated colour
// images; Prolific participants who complete (with a rest break, time left and
// the questions step) and who are screened out, each with the study's fixed
// code; the repeat-worker check before consent; the error page's contact and
// fallback code; the 3:1 selection rings with their word tags; srcset on a 2x
// screen; the lab kiosk mode. Screenshots of every new screen at laptop and
// phone width go to build/screenshots/study-*.png.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { writeStimulus } from '../integration/png.mjs';
import { ARGS, waitScreen, truthOf, play as playAs } from './study_helpers.mjs';

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const SHOTS = path.join(ROOT, 'build', 'screenshots');
const BIN = process.env.TRIAD_BIN;
const TOKEN = 'study-browser-token-0123456789';
const WAIT = 30000;
const LAPTOP = { width: 1280, height: 800 };
const PHONE = { width: 390, height: 844 };
const hasInit = !!BIN && /\binit\b/.test(spawnSync(BIN, ['--help'], { encoding: 'utf8' }).stdout || '');
const skip = hasInit ? false : 'TRIAD_BIN has no `init` command';

let tmp, server, base, output = '';
const contexts = [];
const TESTS = 6, TRAINING = 3, BREAK_EVERY = 3;

before(async () => {
  if (skip) return;
  tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-study-'));
  fs.mkdirSync(SHOTS, { recursive: true });
  const imgs = [];
  for (let i = 0; i < 6; i++) {
    imgs.push(path.join(tmp, `disc-${i}.png`));
    writeStimulus(imgs[i], i, 6, 640);
  }
  const dir = path.join(tmp, 'study');
  const r = spawnSync(BIN, ['init', dir, '--color', '--static', path.join(ROOT, 'static'), '--title', 'Colour discs',
    '--stimuli', ...imgs], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stderr);
  const file = path.join(dir, 'config.json');
  const cfg = JSON.parse(fs.readFileSync(file, 'utf8'));
  cfg.listen.port = 0;
  Object.assign(cfg.protocol, { delay_ms: 300, training_trials: TRAINING, training_max_errors: 0, test_trials: TESTS, validation_trials: 1 });
  Object.assign(cfg.sampling, { batch_size: 20, responses_per_triplet: 5, max_iterations: 2, selector: 'random', final_cv: false, seed: 9 });
  Object.assign(cfg.study, {
    contact: 'Dr. Ada Example, ada@example.org', break_every: BREAK_EVERY, items: 'discs', item: 'disc',
    questions: [
      { id: 'comments', label: 'Any comments on the study?', type: 'text', required: false },
      { id: 'age', label: 'Your age in years', type: 'number', required: false },
      { id: 'hand', label: 'Which hand did you use?', type: 'choice', options: ['left', 'right', 'both'], required: true },
    ],
  });
  Object.assign(cfg.prolific, { completed_code: 'C0MPLETE', screened_out_code: 'SCREENED', failure_code: 'FAILC0DE' });
  fs.writeFileSync(file, JSON.stringify(cfg, null, 2));
  fs.writeFileSync(path.join(dir, 'consent.html'), '<p>You are invited to a study of <strong>colour discs</strong>.</p>\n<ul><li>Voluntary.</li><li>Anonymous.</li></ul>\n');
  server = spawn(BIN, ['serve', file], { env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN }, stdio: ['ignore', 'pipe', 'pipe'] });
  base = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no listening line:\n' + output)), WAIT);
    const onData = (d) => {
      output += d;
      const m = output.match(/listening on http:\/\/127\.0\.0\.1:(\d+)/);
      if (m) { clearTimeout(timer); resolve(`http://127.0.0.1:${m[1]}/`); }
    };
    server.stdout.on('data', onData);
    server.stderr.on('data', onData);
    server.on('exit', (code) => { clearTimeout(timer); reject(new Error(`triad serve exited (${code}):\n${output}`)); });
  });
});

after(async () => {
  for (const c of contexts) await c.close().catch(() => {});
  if (server && server.exitCode === null) server.kill('SIGTERM');
  if (tmp) fs.rmSync(tmp, { recursive: true, force: true });
});

async function browser(viewport, extra = {}) {
  const context = await chromium.launchPersistentContext(fs.mkdtempSync(path.join(tmp, 'profile-')), {
    executablePath: '/usr/bin/chromium', args: ARGS, headless: true, viewport, ...extra,
  });
  contexts.push(context);
  context.setDefaultTimeout(WAIT);
  const page = context.pages()[0] || (await context.newPage());
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  return { context, page, errors };
}

const shot = (page, name) => page.screenshot({ path: path.join(SHOTS, 'study-' + name + '.png'), fullPage: true });
const play = (page, opts = {}) => playAs(page, { truth: (srcs) => truthOf(base, TOKEN, srcs), shot, ...opts });
const adminGet = async (p) => (await fetch(base + p, { headers: { Authorization: 'Bearer ' + TOKEN } })).text();

function contrast(a, b) {
  const lum = ([r, g, b2]) => {
    const f = (c) => { c /= 255; return c <= 0.03928 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4; };
    return 0.2126 * f(r) + 0.7152 * f(g) + 0.0722 * f(b2);
  };
  const [x, y] = [lum(a), lum(b)].sort((p, q) => q - p);
  return (x + 0.05) / (y + 0.05);
}
const rgb = (s) => s.match(/\d+/g).slice(0, 3).map(Number);

test('Prolific participant completes: study text, break, time left, questions, fixed code', { skip, timeout: 300000 }, async () => {
  const { context, page, errors } = await browser(LAPTOP, { deviceScaleFactor: 2 });
  await page.goto(base + '?PROLIFIC_PID=PDONE&STUDY_ID=SCOLOUR&SESSION_ID=XDONE');
  await waitScreen(page, 'consent');
  assert.equal(await page.textContent('#study-title'), 'Colour discs');
  assert.equal(await page.title(), 'Colour discs');
  assert.match(await page.textContent('#consent-text'), /study of colour discs/);
  // (3 + 6 + 1) trials x (0.3 s + 4 s) + 2 min = 2.7 -> 3 minutes
  assert.equal(await page.textContent('#consent-duration'), 'It takes about 3 minutes.');
  assert.match(await page.textContent('#consent-contact'), /Dr\. Ada Example, ada@example\.org/);
  assert.equal(await page.$eval('link[rel=icon]', (l) => l.href), base + 'favicon.svg');
  assert.equal((await fetch(base + 'favicon.svg')).headers.get('content-type'), 'image/svg+xml');
  await shot(page, 'laptop-consent');
  await page.click('#consent-yes');
  await waitScreen(page, 'instructions');
  await page.click('#start');
  await page.waitForFunction(() => document.getElementById('screen-trial').dataset.state === 'ready');
  // The study's wording, and the 2x image on a 2x screen.
  assert.match(await page.textContent('#prompt'), /two<\/strong> discs|two discs/);
  const img = await page.$eval('#choices .choice img', (i) => ({ srcset: i.srcset, current: i.currentSrc, w: i.naturalWidth }));
  assert.match(img.srcset, /^api\/v1\/sessions\/[0-9a-f]+\/trials\/[0-9a-f]+\/images\/0@2x 2x$/);
  assert.match(img.current, /\/images\/0@2x$/);
  assert.equal(img.w, 298, 'the 596 px file at density 2: 298 CSS px');
  // Selection: black and white rings, >= 3:1 against the stage, and a word tag.
  await page.click('#choices .choice[data-pos="0"]');
  const look = await page.$eval('#choices .choice[data-pos="0"]', (b) => ({
    shadow: getComputedStyle(b).boxShadow, tag: getComputedStyle(b, '::after').content,
    stage: getComputedStyle(document.getElementById('choices')).backgroundColor,
  }));
  const rings = look.shadow.match(/rgb\(\d+, \d+, \d+\)/g).map(rgb);
  assert.ok(rings.some((c) => contrast(c, rgb(look.stage)) >= 3), `a ring >= 3:1 against the stage: ${look.shadow} on ${look.stage}`);
  assert.ok(contrast(rings[0], rings[1]) >= 3, 'the two rings contrast with each other (dark and light pictures)');
  assert.match(look.tag, /Selected/);
  await page.click('#choices .choice[data-pos="0"]'); // deselect again

  let phoneShots = false;
  const r = await play(page, {
    shots: 'laptop-trial',
    onBreak: async () => {
      assert.match(await page.textContent('#break-text'), /\d+ questions? to go/);
      if (!phoneShots) {
        await shot(page, 'laptop-break');
        await page.setViewportSize(PHONE);
        await shot(page, 'phone-break');
        await page.setViewportSize(LAPTOP);
        phoneShots = true;
      }
    },
  });
  assert.equal(r.screen, 'questions');
  assert.equal(r.breaks, 2, 'a break after questions 3 and 6 of 7 (none after the last)');
  assert.equal(r.trials, TRAINING + TESTS + 1);
  assert.ok(r.timeLeft.length > 0 && /min left|minute left/.test(r.timeLeft[0]), JSON.stringify(r.timeLeft));
  // The questions step: a required choice, a number, free text.
  await shot(page, 'laptop-questions');
  await page.click('#questions-submit');
  assert.match(await page.textContent('#questions-error'), /Please answer: Which hand/);
  await page.fill('#q-comments', 'Nice discs, "quoted", with a comma');
  await page.fill('#q-age', '41');
  await page.selectOption('#q-hand', 'right');
  await page.setViewportSize(PHONE);
  await shot(page, 'phone-questions');
  await page.setViewportSize(LAPTOP);
  await page.click('#questions-submit');
  await waitScreen(page, 'done');
  assert.equal(await page.textContent('#done-code-value'), 'C0MPLETE');
  assert.equal(await page.getAttribute('#done-prolific-link', 'href'), 'https://app.prolific.com/submissions/complete?cc=C0MPLETE');
  await shot(page, 'laptop-done-prolific');
  // A reload shows the end again, without the questions a second time.
  await page.reload();
  await waitScreen(page, 'done');
  assert.deepEqual(errors, []);
  await context.close();

  const q = await adminGet('api/v1/admin/export/questions.csv');
  assert.match(q, /^session,worker_id,platform,outcome,answered_at,comments,age,hand\r?\n/);
  assert.match(q, /,PDONE,prolific,accepted,[^,]+,"Nice discs, ""quoted"", with a comma",41,right/);
  const pro = await adminGet('api/v1/admin/export/prolific.csv');
  assert.match(pro, /^participant_id,submission_id,study_id,outcome,completion_code,action,reason/);
  assert.match(pro, /PDONE,XDONE,SCOLOUR,accepted,C0MPLETE,APPROVE,/);
  // MTurk's file holds MTurk rows only.
  assert.doesNotMatch(await adminGet('api/v1/admin/export/assignments.csv'), /PDONE|SCOLOUR/);

  // The same participant again, in a fresh browser: told before consent.
  const again = await browser(PHONE);
  await again.page.goto(base + '?PROLIFIC_PID=PDONE&STUDY_ID=SCOLOUR&SESSION_ID=XAGAIN');
  await waitScreen(again.page, 'error');
  assert.equal(await again.page.textContent('#error-title'), 'Already taken part');
  assert.equal(await again.page.isVisible('#consent-yes'), false);
  assert.equal(await again.page.isVisible('#error-code'), false, 'no fallback code for a refusal');
  assert.match(await again.page.textContent('#error-contact'), /ada@example\.org/);
  await shot(again.page, 'phone-repeat-worker');
  await again.context.close();

  // The same finished link in a fresh browser: its done screen at once, no
  // consent, instructions or questions a second time.
  // (No click: consent, instructions or questions would wait for one.)
  const fresh = await browser(PHONE);
  await fresh.page.goto(base + '?PROLIFIC_PID=PDONE&STUDY_ID=SCOLOUR&SESSION_ID=XDONE');
  await waitScreen(fresh.page, 'done');
  assert.equal(await fresh.page.textContent('#done-code-value'), 'C0MPLETE');
  assert.equal(await fresh.page.getAttribute('#screen-done', 'data-outcome'), 'accepted');
  await shot(fresh.page, 'phone-done-fresh-browser');
  assert.deepEqual(fresh.errors, []);
  await fresh.context.close();
});

test('Prolific participant screened out by the practice gets the screened-out code', { skip, timeout: 240000 }, async () => {
  const { context, page, errors } = await browser(PHONE);
  await page.goto(base + '?PROLIFIC_PID=PSCREEN&STUDY_ID=SCOLOUR&SESSION_ID=XSCREEN');
  await waitScreen(page, 'consent');
  await shot(page, 'phone-consent');
  await page.click('#consent-yes');
  await page.click('#start');
  const r = await play(page, { wrong: true, shots: 'phone-trial' });
  assert.equal(r.screen, 'done', 'no questions step for a screened-out participant');
  assert.equal(await page.getAttribute('#screen-done', 'data-outcome'), 'rejected_training');
  assert.equal(await page.textContent('#done-code-value'), 'SCREENED');
  assert.match(await page.textContent('#done-text'), /screened out/);
  assert.equal(await page.getAttribute('#done-prolific-link', 'href'), 'https://app.prolific.com/submissions/complete?cc=SCREENED');
  await shot(page, 'phone-done-screened-out');
  await page.setViewportSize(LAPTOP);
  await shot(page, 'laptop-done-screened-out');
  assert.deepEqual(errors, []);
  await context.close();
  assert.match(await adminGet('api/v1/admin/export/prolific.csv'), /PSCREEN,XSCREEN,SCOLOUR,rejected_training,SCREENED,SCREENED_OUT,/);
});

test('a failure on our side: friendly error page with contact and the failure code', { skip, timeout: 120000 }, async () => {
  for (const [name, viewport] of [['laptop', LAPTOP], ['phone', PHONE]]) {
    const { context, page } = await browser(viewport);
    await page.route('**/api/v1/sessions', (route) => route.fulfill({
      status: 500, contentType: 'application/json', body: '{"error":{"code":"internal","message":"internal server error"}}',
    }));
    await page.goto(base + '?PROLIFIC_PID=PFAIL' + name + '&STUDY_ID=SCOLOUR&SESSION_ID=XFAIL');
    await waitScreen(page, 'consent');
    await page.click('#consent-yes');
    await page.click('#start');
    await waitScreen(page, 'error');
    assert.match(await page.textContent('#error-text'), /Our server had a problem \(internal\)\. Please try again/);
    assert.doesNotMatch(await page.textContent('#error-text'), /internal server error/);
    assert.equal(await page.textContent('#error-code-value'), 'FAILC0DE');
    assert.equal(await page.getAttribute('#error-prolific-link', 'href'), 'https://app.prolific.com/submissions/complete?cc=FAILC0DE');
    assert.match(await page.textContent('#error-contact'), /Dr\. Ada Example/);
    assert.equal(await page.isVisible('#error-retry'), true);
    await shot(page, name + '-error');
    await context.close();
  }
});

test('lab kiosk: no platform ids, a fresh participant after "Next participant"', { skip, timeout: 240000 }, async () => {
  // The same study folder, served in kiosk mode with its own database.
  const dir = path.join(tmp, 'study');
  const cfg = JSON.parse(fs.readFileSync(path.join(dir, 'config.json'), 'utf8'));
  cfg.database = 'kiosk.db';
  cfg.study.kiosk = true;
  cfg.study.questions = [];
  const file = path.join(dir, 'kiosk.json');
  fs.writeFileSync(file, JSON.stringify(cfg, null, 2));
  const k = spawn(BIN, ['serve', file], { env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN }, stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  const kbase = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no listening line:\n' + out)), WAIT);
    const onData = (d) => { out += d; const m = out.match(/listening on http:\/\/127\.0\.0\.1:(\d+)/); if (m) { clearTimeout(timer); resolve(`http://127.0.0.1:${m[1]}/`); } };
    k.stdout.on('data', onData);
    k.stderr.on('data', onData);
  });
  try {
    assert.match(out, /lab kiosk: http:\/\/127\.0\.0\.1:\d+\/ \(no platform ids/);
    const { context, page, errors } = await browser(LAPTOP);
    await page.goto(kbase + '?PROLIFIC_PID=IGNORED&STUDY_ID=S&SESSION_ID=X');
    await waitScreen(page, 'consent');
    await page.click('#consent-yes');
    await page.click('#start');
    const r = await playAs(page, { truth: (srcs) => truthOf(kbase, TOKEN, srcs), shot });
    assert.equal(r.screen, 'done');
    assert.equal(await page.isVisible('#done-code'), false, 'no code in the lab');
    assert.equal(await page.isVisible('#done-next-participant'), true);
    await shot(page, 'laptop-done-kiosk');
    await page.click('#done-next-participant');
    await waitScreen(page, 'consent'); // the next participant, not "already taken part"
    const parts = JSON.parse(await (await fetch(kbase + 'api/v1/admin/participants', { headers: { Authorization: 'Bearer ' + TOKEN } })).text());
    assert.equal(parts.participants.length, 1);
    assert.match(parts.participants[0].worker_id, /^kiosk-[0-9a-f]{18}$/);
    assert.equal(parts.participants[0].platform, 'kiosk');
    assert.deepEqual(errors, []);
    await context.close();
  } finally {
    k.kill('SIGTERM');
  }
});
