// match.test.mjs: a participant's whole matching study (paper §7.2) in real
// headless Chromium against the real `triad serve` ($TRIAD_BIN): the consent
// (the config's study.consent_file), the introduction's wait, the practice trial, every trial with grid clicks,
// slider moves, undo and redo through the real editor (static/editor.js), the
// review's ratings, and the MTurk and Prolific completions; then the server's
// record must hold exactly the operations made, and its final points the
// points the screen showed (record = screen: clicks on a slider's track,
// drags, arrow keys and grid clicks, replayed against the export); no
// technical line for participants; the dashboard shows only the matching
// panels. The space is the
// repository's demo space. Screenshots go to build/screenshots/match-*.png
// (laptop and phone width).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const SHOTS = path.join(ROOT, 'build', 'screenshots');
const BIN = process.env.TRIAD_BIN;
const TOKEN = 'browser-test-admin-token-0123456789';
const WAIT = 30000;
const LAPTOP = { width: 1280, height: 800 };
const PHONE = { width: 390, height: 844 };
const INTRO_MS = 3000;
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];
const METALS = JSON.parse(fs.readFileSync(path.join(ROOT, 'config', 'demo-space.json'), 'utf8')).ids;

let tmp, server, base, output = '';
const contexts = [];

before(async () => {
  tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-match-browser-'));
  fs.mkdirSync(SHOTS, { recursive: true });
  fs.writeFileSync(path.join(tmp, 'consent.html'), '<p id="own-consent">Our own consent text for the matching study.</p>\n');
  const cfg = {
    name: 'match-browser', kind: 'matching', listen: { address: '127.0.0.1', port: 0 },
    database: path.join(tmp, 'match.db'), admin_token_env: 'TRIAD_ADMIN_TOKEN', static_dir: path.join(ROOT, 'static'),
    study: { consent_file: 'consent.html', contact: 'The Lab <lab@example.org>' },
    stimuli: METALS.map((id) => ({ id, image: `stimuli/merl-metals/${id}.png` })),
    space: { embedding: path.join(ROOT, 'config', 'demo-space.json'), images: path.join(ROOT, 'static', 'space', 'stpeters') },
    matching: {
      intro_min_ms: INTRO_MS,
      training: { start: 'gold-paint', target: 'nickel' },
      tasks: [
        { id: 'specular_shape', prompt: 'Match the shape and sharpness of the highlight.', start: 'grease-covered-steel', target: 'ss440' },
        { id: 'glossy', prompt: 'Make the material as mirror-like as the target.', start: 'aventurnine', target: 'chrome' },
      ],
    },
  };
  const file = path.join(tmp, 'config.json');
  fs.writeFileSync(file, JSON.stringify(cfg, null, 2));
  server = spawn(BIN, ['serve', file], { env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN }, stdio: ['ignore', 'pipe', 'pipe'] });
  base = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no listening line:\n' + output)), WAIT);
    const onData = (chunk) => {
      output += chunk;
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

async function open(viewport, query, page_ = 'match.html?') {
  const dir = fs.mkdtempSync(path.join(tmp, 'profile-'));
  const context = await chromium.launchPersistentContext(dir, { executablePath: '/usr/bin/chromium', args: CHROMIUM_ARGS, headless: true, viewport });
  contexts.push(context);
  context.setDefaultTimeout(WAIT);
  // What the introduction's wait line said first (read without racing the countdown).
  await context.addInitScript(() => {
    document.addEventListener('DOMContentLoaded', () => {
      const w = document.getElementById('intro-wait');
      if (!w) return;
      new MutationObserver(() => { if (!window.__introWait && w.textContent) window.__introWait = { text: w.textContent, disabled: document.getElementById('intro-go').disabled }; })
        .observe(w, { childList: true, characterData: true, subtree: true });
    });
  });
  const page = context.pages()[0] || (await context.newPage());
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); }); // CSP violations, failed loads
  // The MTurk submit target is another site: answer it locally.
  await context.route('https://workersandbox.mturk.com/**', (route) => route.fulfill({ status: 200, contentType: 'text/html', body: '<p>submitted</p>' }));
  await page.goto(base + page_ + query);
  return { context, page, errors };
}

const admin = async (p) => (await fetch(base + p, { headers: { Authorization: 'Bearer ' + TOKEN } })).json();

// All images of the editor have loaded (the grid re-renders after each click;
// cells off the box have no image).
async function settled(page) {
  await page.waitForFunction(() => [...document.querySelectorAll('#editor img')].filter((i) => i.getAttribute('src')).every((i) => i.complete && i.naturalWidth > 0));
}

async function waitTrial(page, title) {
  await page.waitForFunction((t) => document.body.dataset.screen === 'trial' && document.getElementById('trial-title').textContent === t, title);
  await page.waitForSelector('#editor .ed-slider');
  await settled(page);
}

// The consent step: the config's text, then "I agree".
async function consent(page, shot) {
  await page.waitForSelector('#screen-consent:not([hidden])');
  assert.equal(await page.textContent('#own-consent'), 'Our own consent text for the matching study.');
  assert.match(await page.textContent('#consent-contact'), /The Lab <lab@example\.org>/);
  if (shot) await page.screenshot({ path: path.join(SHOTS, shot) });
  await page.click('#consent-yes');
}

async function saved(page) {
  await page.waitForFunction(() => document.getElementById('save-state').textContent === 'Saved');
}

test('one participant completes the matching study in Chromium (laptop), every operation recorded', async () => {
  const { page, errors } = await open(LAPTOP, 'workerId=WB1&assignmentId=AB1&hitId=HB&turkSubmitTo=https%3A%2F%2Fworkersandbox.mturk.com');
  await consent(page, 'match-consent-laptop.png');
  // the introduction cannot be left at once
  await page.waitForSelector('#screen-intro:not([hidden])');
  const first = await page.waitForFunction(() => window.__introWait).then((h) => h.jsonValue());
  assert.match(first.text, /Please read this first/);
  assert.equal(first.disabled, true);
  await page.screenshot({ path: path.join(SHOTS, 'match-intro-laptop.png') });
  await page.waitForFunction(() => !document.getElementById('intro-go').disabled);
  await page.click('#intro-go');
  // practice: one grid click, then Done
  await waitTrial(page, 'Practice');
  assert.equal(await page.locator('#editor .ed-target-img').count(), 1);
  assert.equal(await page.locator('#editor .ed-meta, #editor .ed-coords').count(), 0, 'no technical line for participants');
  assert.doesNotMatch(await page.textContent('body'), /of the variance|embedding file/);
  const cell = page.locator('#editor .ed-cell:not(.ed-current):not([disabled])').first();
  const col = Number(await cell.getAttribute('data-col'));
  await cell.click();
  await saved(page);
  await page.click('#trial-done');
  const made = []; // [condition, types]
  for (let i = 1; i <= 4; i++) {
    await waitTrial(page, `Trial ${i} of 4`);
    const withGrid = (await page.locator('#editor .ed-cell').count()) > 0;
    const types = [];
    if (withGrid) {
      await page.locator('#editor .ed-cell:not(.ed-current):not([disabled])').last().click();
      types.push('grid');
      await settled(page);
      if (i <= 2) await page.screenshot({ path: path.join(SHOTS, 'match-trial-grid-laptop.png') });
    } else if (i <= 2 || !fs.existsSync(path.join(SHOTS, 'match-trial-sliders-laptop.png'))) {
      await page.screenshot({ path: path.join(SHOTS, 'match-trial-sliders-laptop.png') });
    }
    // a slider moved with the keyboard (fires input and change, as a drag does)
    await page.focus('#editor .ed-slider[data-axis="0"]');
    await page.keyboard.press('ArrowRight');
    types.push('slider');
    await saved(page);
    await page.click('#editor .ed-undo');
    types.push('undo');
    await page.click('#editor .ed-redo');
    types.push('redo');
    await saved(page);
    await page.click('#trial-done');
    made.push([withGrid ? 1 : 3, types]);
  }
  assert.equal(made.filter(([c]) => c === 1).length, 2);
  // the review: each result beside its target, a rating each
  await page.waitForSelector('#screen-review:not([hidden])');
  await page.waitForFunction(() => [...document.querySelectorAll('#review-list img')].every((i) => i.complete && i.naturalWidth > 0));
  assert.equal(await page.locator('#review-list li').count(), 4);
  await page.screenshot({ path: path.join(SHOTS, 'match-review-laptop.png'), fullPage: true });
  const items = page.locator('#review-list li');
  for (let k = 0; k < 4; k++) {
    await items.nth(k).locator('label').nth(3).click(); // rating 4
    await page.waitForFunction((n) => document.querySelectorAll('#review-list input:checked').length >= n || document.body.dataset.screen === 'done', k + 1);
  }
  await page.waitForSelector('#screen-done:not([hidden])');
  assert.equal(await page.isVisible('#mturk-form'), true);
  assert.match(await page.getAttribute('#mturk-form', 'action'), /^https:\/\/workersandbox\.mturk\.com\/mturk\/externalSubmit$/);
  const code = await page.inputValue('#mturk-code');
  assert.match(code, /^[0-9A-F]{10}$/);
  await page.screenshot({ path: path.join(SHOTS, 'match-done-laptop.png') });
  assert.deepEqual(errors, []);
  // the server's record: exactly the operations made, in order
  const dump = (await admin('api/v1/admin/export/match.json')).study;
  const mine = dump.trials.filter((t) => t.worker_id === 'WB1');
  assert.equal(mine.length, 5);
  assert.deepEqual(mine[0].ops.map((o) => o.type), ['grid']);
  assert.equal(mine[0].ops[0].col, col + 2); // the column 0-4 (the editor's offset -2..2)
  mine.slice(1).forEach((t, k) => {
    assert.equal(t.condition, made[k][0]);
    assert.deepEqual(t.ops.map((o) => o.type), made[k][1]);
    assert.deepEqual(t.final, t.ops.at(-1).point);
    assert.equal(t.rating, 4);
    for (const o of t.ops) assert.ok(Math.abs(o.client_ms - o.server_ms) < 60000); // the client clock is epoch ms
  });
  const an = await admin('api/v1/admin/match/analysis');
  assert.equal(an.trials.length, 4);
  assert.ok(an.trials.every((t) => t.time_s > 0 && t.image_mse >= 0));
});

test('a Prolific participant on a phone: practice, trials without edits, completion link', async () => {
  const { page, errors } = await open(PHONE, 'PROLIFIC_PID=PB2&STUDY_ID=ST&SESSION_ID=SE');
  await consent(page);
  await page.waitForSelector('#screen-intro:not([hidden])');
  await page.screenshot({ path: path.join(SHOTS, 'match-intro-phone.png') });
  await page.waitForFunction(() => !document.getElementById('intro-go').disabled);
  await page.click('#intro-go');
  await waitTrial(page, 'Practice');
  await page.screenshot({ path: path.join(SHOTS, 'match-trial-phone.png'), fullPage: true });
  // a reload resumes the same session and trial
  await page.reload();
  await waitTrial(page, 'Practice');
  await page.click('#trial-done');
  for (let i = 1; i <= 4; i++) {
    await waitTrial(page, `Trial ${i} of 4`);
    await page.click('#trial-done');
  }
  await page.waitForSelector('#screen-review:not([hidden])');
  await page.screenshot({ path: path.join(SHOTS, 'match-review-phone.png'), fullPage: true });
  const items = page.locator('#review-list li');
  for (let k = 0; k < 4; k++) {
    await items.nth(k).locator('label').nth(1).click();
    await page.waitForFunction((n) => document.querySelectorAll('#review-list input:checked').length >= n || document.body.dataset.screen === 'done', k + 1);
  }
  await page.waitForSelector('#screen-done:not([hidden])');
  assert.match(await page.getAttribute('#done-prolific-link', 'href'), /^https:\/\/app\.prolific\.com\/submissions\/complete\?cc=[0-9A-F]{10}$/);
  await page.screenshot({ path: path.join(SHOTS, 'match-done-phone.png') });
  assert.deepEqual(errors, []);
  const dump = (await admin('api/v1/admin/export/match.json')).study;
  const mine = dump.trials.filter((t) => t.worker_id === 'PB2');
  assert.equal(mine.length, 5);
  assert.ok(mine.every((t) => t.ops.length === 0 && t.finished_at));
  assert.ok(mine.slice(1).every((t) => t.rating === 2));
});

// The point the screen shows: the large view's image (its x, full precision).
const shownPoint = (page) => page.$eval('#editor .ed-view', (i) => new URL(i.getAttribute('src'), location.href).searchParams.get('x').split(',').map(Number));
const csvRows = (text) => {
  const [head, ...rows] = text.trim().split(/\r?\n/).map((l) => l.split(','));
  return rows.map((r) => Object.fromEntries(head.map((h, i) => [h, r[i]])));
};

test('record = screen: track clicks, drags, arrow keys and grid clicks are the record, and the export ends where the screen did', async () => {
  const { page, errors } = await open(LAPTOP, 'worker_id=RS1');
  await consent(page);
  await page.waitForFunction(() => !document.getElementById('intro-go').disabled);
  await page.click('#intro-go');
  await waitTrial(page, 'Practice');
  await page.click('#trial-done');
  const track = async (a, frac) => {
    const box = await page.locator('#editor .ed-slider').nth(a).boundingBox();
    return { x: box.x + box.width * frac, y: box.y + box.height / 2 };
  };
  // a point on slider a's track well away from its thumb
  const away = async (a) => {
    const at = await page.locator('#editor .ed-slider').nth(a).evaluate((s) => (s.value - s.min) / (s.max - s.min));
    return track(a, at < 0.5 ? 0.8 : 0.2);
  };
  const made = []; // per trial: {types, shown}
  for (let i = 1; i <= 4; i++) {
    await waitTrial(page, `Trial ${i} of 4`);
    const start = await shownPoint(page);
    const withGrid = (await page.locator('#editor .ed-cell').count()) > 0;
    const types = [];
    // one click on a slider's track: the picture moves, and that is one operation
    let at = await away(0);
    await page.mouse.click(at.x, at.y);
    types.push('slider');
    assert.notDeepEqual(await shownPoint(page), start, `the click at ${JSON.stringify(at)} moved the picture`);
    if (i >= 3) {
      // a drag on another slider, then arrow keys on it
      at = await track(1, 0.3);
      await page.mouse.move(at.x, at.y);
      await page.mouse.down();
      for (const f of [0.45, 0.6, 0.7]) await page.mouse.move((await track(1, f)).x, at.y, { steps: 3 });
      await page.mouse.up();
      types.push('slider');
      await page.keyboard.press('ArrowRight');
      await page.keyboard.press('ArrowRight');
      types.push('slider', 'slider');
    }
    if (withGrid) {
      await page.locator('#editor .ed-cell:not(.ed-current):not([disabled])').first().click();
      types.push('grid');
    }
    // a last track click and Done at once, before anything is acknowledged
    at = await away(withGrid ? 2 : 1);
    await page.mouse.click(at.x, at.y);
    types.push('slider');
    const shown = await shownPoint(page);
    await page.click('#trial-done');
    made.push({ condition: withGrid ? 1 : 3, types, shown, start });
  }
  await page.waitForSelector('#screen-review:not([hidden])');
  assert.deepEqual(errors, []);
  assert.ok(made.some((m) => m.condition === 3) && made.some((m) => m.condition === 1));
  // the server's record: the operations made, chained from the start to the point shown
  const dump = (await admin('api/v1/admin/export/match.json')).study;
  const mine = dump.trials.filter((t) => t.worker_id === 'RS1').slice(1);
  assert.equal(mine.length, 4);
  mine.forEach((t, k) => {
    const m = made[k];
    assert.equal(t.condition, m.condition);
    assert.deepEqual(t.ops.map((o) => o.type), m.types, `trial ${k + 1}: ${JSON.stringify(t.ops.map((o) => [o.axis, o.point, o.client_ms]))}`);
    assert.deepEqual(t.start, m.start, `trial ${k + 1}: the screen started at the trial's start`);
    assert.deepEqual(t.ops.at(-1).point, m.shown, `trial ${k + 1}: the last operation is the last point shown`);
    assert.deepEqual(t.final, m.shown, `trial ${k + 1}: the final point is the last point shown`);
  });
  // the CSV the researcher analyses says the same
  const csv = await (await fetch(base + 'api/v1/admin/export/match_trials.csv', { headers: { Authorization: 'Bearer ' + TOKEN } })).text();
  const rows = csvRows(csv).filter((r) => r.worker_id === 'RS1');
  assert.equal(rows.length, 4);
  rows.forEach((r, k) => {
    const m = made[k];
    assert.equal(Number(r.n_slider), m.types.filter((x) => x === 'slider').length, `trial ${k + 1}: n_slider`);
    assert.equal(Number(r.n_grid), m.types.filter((x) => x === 'grid').length, `trial ${k + 1}: n_grid`);
    assert.deepEqual(r.final.split(' ').map(Number), m.shown, `trial ${k + 1}: final in match_trials.csv`);
    assert.notDeepEqual(r.final, r.start);
  });
});

test('consent: declining records nothing; a repeat worker hears it before the consent', async () => {
  const before = (await admin('api/v1/admin/export/match.json')).study.trials.length;
  const a = await open(LAPTOP, 'worker_id=DECLINES1');
  await a.page.waitForSelector('#screen-consent:not([hidden])');
  await a.page.click('#consent-no');
  await a.page.waitForSelector('#screen-declined:not([hidden])');
  assert.equal((await admin('api/v1/admin/export/match.json')).study.trials.length, before, 'nothing recorded');
  assert.deepEqual(a.errors, []);
  // WB1 finished the study above: a new visit (a new browser) is told so, with no consent shown
  const b = await open(LAPTOP, 'worker_id=WB1');
  await b.page.waitForSelector('#screen-error:not([hidden])');
  assert.equal(await b.page.textContent('#error-title'), 'Already taken part');
  assert.equal(await b.page.isVisible('#screen-consent'), false);
});

test('the dashboard shows the matching panels only: summaries, tests, error curves, participants', async () => {
  const { page, errors } = await open(LAPTOP, '', 'admin.html');
  await page.fill('#token', TOKEN);
  await page.click('#login-form button[type=submit]');
  await page.waitForSelector('#match-card:not([hidden])');
  await page.waitForFunction(() => document.querySelectorAll('#match-summary tbody tr').length > 0);
  // all tasks + 2 tasks, each in 2 conditions
  assert.equal(await page.locator('#match-summary tbody tr').count(), 6);
  assert.ok((await page.locator('#match-tests tbody tr').count()) >= 3 * 6);
  assert.equal(await page.locator('#match-curves svg').count(), 2);
  assert.ok((await page.locator('#match-curves svg path').count()) >= 2 + 4); // axes + a line per trial
  // only the matching panels (and the server's log): none of the triplet study's
  for (const sel of ['#stat-responses', '#h-batches', '#h-funnel', '#h-time', '#h-emb', '#h-lambda', '#h-dl', '#parts-table'])
    assert.equal(await page.isVisible(sel), false, `${sel} is a triplet panel`);
  assert.equal(await page.isVisible('#log-card'), true);
  assert.doesNotMatch(await page.innerText('body'), /No participant has been accepted yet|RESPONSES|30,000/i);
  // the participants, one row each, with their progress
  const workers = new Set((await admin('api/v1/admin/match/analysis?curves=0')).trials.map((t) => t.worker_id));
  assert.equal(await page.locator('#match-parts tbody tr').count(), workers.size);
  assert.match(await page.textContent('#match-parts'), /WB1\s*finished\s*4 \/ 4\s*4 \/ 4/);
  await page.screenshot({ path: path.join(SHOTS, 'match-admin-page.png'), fullPage: true });
  await page.locator('#match-card').scrollIntoViewIfNeeded();
  await page.locator('#match-card').screenshot({ path: path.join(SHOTS, 'match-admin-laptop.png') });
  assert.deepEqual(errors, []);
});
