// editor.test.mjs: the perceptual editor (static/editor.html, editor.js, paper §7.1)
// in real headless Chromium against `triad space serve` ($TRIAD_BIN) on the demo's
// space (config/demo.json: config/demo-space.json and static/space/stpeters).
//
// Covers: clicking the grid moves the sliders and re-centres every row; dragging a
// slider updates the grid; undo and redo restore states; the target view shows;
// keyboard operation; every operation logged with its time; the sliders-only
// condition; no page errors; record = screen (a click on a slider's track, a drag, arrow
// keys, grid clicks and keys are each one operation, the log replays to the point on screen,
// undo returns to the start); cells beyond the box grey with the reason. Screenshots at laptop and phone width go to
// build/screenshots/editor-*.png.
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
const WAIT = 30000; // generous: the machine may be busy; nothing here measures speed
const LAPTOP = { width: 1366, height: 768 };
const PHONE = { width: 390, height: 844 };
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];

const hasSpace = !!BIN && /\bspace\b/.test(spawnSync(BIN, ['--help'], { encoding: 'utf8' }).stdout || '');
const skip = hasSpace ? false : 'TRIAD_BIN has no `space` command';

let server, base, tmp, browser, output = '';

before(async () => {
  if (skip) return;
  tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-editor-'));
  fs.mkdirSync(SHOTS, { recursive: true });
  server = spawn(BIN, ['space', 'serve', '--config', path.join(ROOT, 'config/demo.json'), '--listen', '127.0.0.1:0'],
    { stdio: ['ignore', 'pipe', 'pipe'] });
  base = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('no URL from triad space serve:\n' + output)), WAIT);
    const onData = (chunk) => {
      output += chunk;
      const m = output.match(/http:\/\/127\.0\.0\.1:(\d+)\//);
      if (m) { clearTimeout(timer); resolve(`http://127.0.0.1:${m[1]}/`); }
    };
    server.stdout.on('data', onData);
    server.stderr.on('data', onData);
    server.on('exit', (code) => { clearTimeout(timer); reject(new Error(`triad space serve exited (${code}):\n${output}`)); });
  });
  browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: CHROMIUM_ARGS, headless: true });
});

after(async () => {
  if (browser) await browser.close().catch(() => {});
  if (server && server.exitCode === null) server.kill('SIGTERM');
  if (tmp) fs.rmSync(tmp, { recursive: true, force: true });
});

async function open(query, viewport = LAPTOP) {
  const page = await browser.newPage({ viewport });
  page.setDefaultTimeout(WAIT);
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(base + 'editor.html' + query);
  await page.waitForFunction(() => window.triadEditor);
  await settled(page);
  return { page, errors };
}

// Every image of the editor loaded (complete, with pixels).
async function settled(page) {
  await page.waitForFunction(() => [...document.querySelectorAll('.ed-root img[src]')]
    .every((i) => i.complete && i.naturalWidth > 0));
}

const sliderValues = (page) => page.$$eval('.ed-slider', (s) => s.map((e) => Number(e.value)));
const point = (page) => page.evaluate(() => window.triadEditor.getPoint());
const opLog = (page) => page.evaluate(() => window.triadEditor.log);
const cellSrc = (page, a, col) => page.$eval(`.ed-cell[data-axis="${a}"][data-col="${col}"] img`, (i) => i.getAttribute('src'));
const xOf = (src) => new URL(src, 'http://x/').searchParams.get('x').split(',').map(Number);
const same = (a, b) => a.every((v, i) => v === b[i]);
const close = (a, b, tol = 1e-4) => a.length === b.length && a.every((v, i) => Math.abs(v - b[i]) <= tol * (1 + Math.abs(v)));

test('the grid, the sliders, undo and redo, and the target view', { skip }, async () => {
  const space = await (await fetch(base + 'api/v1/space')).json();
  const d = space.dimensions;
  const target = space.stimuli[4].x;
  const { page, errors } = await open(`?target=${target.join(',')}`);
  try {
    // a grid of d rows x 5, the current point in the centre column, sliders at the centre
    assert.equal(await page.locator('.ed-row').count(), d);
    assert.equal(await page.locator('.ed-cell').count(), 5 * d);
    assert.equal(await page.locator('.ed-slider').count(), d);
    const p0 = await point(page);
    assert.ok(close(p0, space.centre));
    assert.ok(close(await sliderValues(page), p0));
    for (let a = 0; a < d; a++) assert.ok(close(xOf(await cellSrc(page, a, 0)), p0));

    // the target view shows the target point's image
    const tgt = page.locator('.ed-target-img');
    await tgt.waitFor();
    assert.ok(close(xOf(await tgt.getAttribute('src')), target));
    assert.ok(await tgt.evaluate((i) => i.complete && i.naturalWidth > 0));

    // increasing order along each row
    const row0 = [];
    for (const c of [-2, -1, 0, 1, 2]) row0.push(xOf(await cellSrc(page, 0, c))[0]);
    for (let k = 1; k < 5; k++) assert.ok(row0[k] > row0[k - 1] || row0[k] === row0[k - 1], JSON.stringify(row0));

    // clicking a grid image makes it current: the slider moves and every row re-centres
    const clicked = xOf(await cellSrc(page, 0, 1));
    await page.click('.ed-cell[data-axis="0"][data-col="1"]');
    await settled(page);
    const p1 = await point(page);
    assert.ok(close(p1, clicked), `${p1} vs ${clicked}`);
    assert.ok(p1[0] > p0[0]);
    assert.ok(close(await sliderValues(page), p1));
    for (let a = 0; a < d; a++) assert.ok(close(xOf(await cellSrc(page, a, 0)), p1), `row ${a} re-centred`);
    assert.ok(close(xOf(await page.getAttribute('.ed-view', 'src')), p1), 'the large view follows');

    // dragging a slider updates the grid
    const before = await cellSrc(page, 0, 0);
    const box = await page.locator('.ed-slider').nth(1).boundingBox();
    await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width * 0.7, box.y + box.height / 2, { steps: 5 });
    await page.mouse.move(box.x + box.width * 0.85, box.y + box.height / 2, { steps: 5 });
    await page.mouse.up();
    await settled(page);
    const p2 = await point(page);
    assert.ok(p2[1] > p1[1], `slider 2 moved: ${p1} -> ${p2}`);
    assert.equal(p2[0], p1[0]);
    assert.ok(close((await sliderValues(page)), p2));
    assert.notEqual(await cellSrc(page, 0, 0), before);
    for (let a = 0; a < d; a++) assert.ok(close(xOf(await cellSrc(page, a, 0)), p2));
    const row1 = [];
    for (const c of [-2, -1, 0, 1, 2]) {
      const s = await page.$eval(`.ed-cell[data-axis="1"][data-col="${c}"]`, (b) => b.disabled ? null : b.querySelector('img').getAttribute('src'));
      if (s) row1.push(xOf(s)[1]);
    }
    assert.ok(row1.includes(p2[1]));

    // undo and redo restore the states
    await page.click('.ed-undo');
    await settled(page);
    assert.ok(close(await point(page), p1));
    assert.ok(close(await sliderValues(page), p1));
    assert.ok(close(xOf(await cellSrc(page, 2, 0)), p1));
    await page.click('.ed-undo');
    assert.ok(close(await point(page), p0));
    assert.ok(await page.isDisabled('.ed-undo'));
    await page.click('.ed-redo');
    await page.click('.ed-redo');
    await settled(page);
    assert.ok(close(await point(page), p2));
    assert.ok(await page.isDisabled('.ed-redo'));

    // the keyboard: into the grid, along a row, pick; ctrl+Z undoes
    await page.focus('.ed-cell[tabindex="0"]');
    await page.keyboard.press('ArrowDown');
    await page.keyboard.press('ArrowLeft');
    const kb = xOf(await page.evaluate(() => document.activeElement.querySelector('img').getAttribute('src')));
    await page.keyboard.press('Enter');
    assert.ok(close(await point(page), kb));
    await page.keyboard.press('Control+z');
    assert.ok(close(await point(page), p2));
    await page.keyboard.press('Control+Shift+z');
    assert.ok(close(await point(page), kb));
    // a slider by keyboard
    await page.focus('.ed-slider[data-axis="0"]');
    await page.keyboard.press('ArrowRight');
    assert.ok((await point(page))[0] > kb[0]);

    // every operation is logged with its time
    const log = await opLog(page);
    const types = log.map((o) => o.type);
    assert.deepEqual(types.slice(0, 7), ['grid', 'slider', 'undo', 'undo', 'redo', 'redo', 'grid']);
    assert.deepEqual(types.slice(7), ['undo', 'redo', 'slider']);
    assert.equal(log[0].axis, 0);
    assert.equal(log[0].column, 1);
    assert.equal(log[1].axis, 1);
    assert.ok(close(log[1].from, p1) && close(log[1].to, p2));
    for (let k = 0; k < log.length; k++) {
      assert.equal(log[k].seq, k + 1);
      assert.ok(Number.isFinite(log[k].t) && (k === 0 || log[k].t >= log[k - 1].t));
      assert.ok(!Number.isNaN(Date.parse(log[k].time)));
    }
    assert.equal(await page.textContent('#op-count'), String(log.length));

    // the step control changes the grid's spacing, and is logged
    const wide = xOf(await cellSrc(page, 0, 1))[0] - (await point(page))[0];
    await page.selectOption('.ed-step', '0');
    const narrow = xOf(await cellSrc(page, 0, 1))[0] - (await point(page))[0];
    assert.ok(narrow > 0 && narrow < wide, `${narrow} < ${wide}`);
    assert.equal((await opLog(page)).at(-1).type, 'step');

    await settled(page);
    await page.screenshot({ path: path.join(SHOTS, 'editor-laptop.png') });
    assert.deepEqual(errors, []);
  } finally {
    await page.close();
  }
});

test('phone width and the sliders-only condition', { skip }, async () => {
  const { page, errors } = await open('?conditions=sliders', PHONE);
  try {
    assert.equal(await page.locator('.ed-grid').count(), 0);
    assert.ok((await page.locator('.ed-slider').count()) >= 1);
    await page.focus('.ed-slider[data-axis="0"]');
    await page.keyboard.press('ArrowLeft');
    assert.equal((await opLog(page))[0].type, 'slider');
    // nothing wider than the screen
    assert.ok(await page.evaluate(() => document.documentElement.scrollWidth <= window.innerWidth + 1));
    await page.screenshot({ path: path.join(SHOTS, 'editor-phone-sliders.png'), fullPage: true });
    assert.deepEqual(errors, []);
  } finally {
    await page.close();
  }
  const g = await open('', PHONE);
  try {
    assert.ok(await g.page.evaluate(() => document.documentElement.scrollWidth <= window.innerWidth + 1));
    await g.page.screenshot({ path: path.join(SHOTS, 'editor-phone.png'), fullPage: true });
    assert.deepEqual(g.errors, []);
  } finally {
    await g.page.close();
  }
});

// The point the screen shows: the large view's image, the sliders and the coordinates line.
async function shown(page) {
  return page.evaluate(() => ({
    view: new URL(document.querySelector('.ed-view').getAttribute('src'), location.href).searchParams.get('x').split(',').map(Number),
    sliders: [...document.querySelectorAll('.ed-slider')].map((s) => Number(s.value)),
    steps: [...document.querySelectorAll('.ed-slider')].map((s) => Number(s.step)),
  }));
}

// Replays the log from start: each operation starts where the one before ended, and the last
// ends at the point on screen.
function replay(log, start) {
  let x = start;
  for (const op of log.filter((o) => o.type !== 'step')) {
    assert.ok(close(op.from, x, 1e-12), `op ${op.seq} (${op.type}) starts at ${op.from}, the screen was at ${x}`);
    x = op.to;
  }
  return x;
}

test('record = screen: track clicks, drags, arrow keys and the grid are each one operation', { skip }, async () => {
  const { page, errors } = await open('');
  try {
    const p0 = await point(page);
    const track = async (a, frac) => {
      const box = await page.locator('.ed-slider').nth(a).boundingBox();
      return { x: box.x + box.width * frac, y: box.y + box.height / 2 };
    };
    const expectOps = async (n, what) => {
      const log = await opLog(page);
      assert.equal(log.filter((o) => o.type !== 'step').length, n, `${what}: ${JSON.stringify(log.map((o) => o.type))}`);
      assert.equal(await page.textContent('#op-count'), String(log.length), `${what}: the page's count`);
      await settled(page);
      const s = await shown(page);
      const last = replay(log, p0);
      assert.ok(close(last, s.view, 1e-12), `${what}: the log ends at ${last}, the view shows ${s.view}`);
      assert.ok(close(last, await point(page), 1e-12));
      s.sliders.forEach((v, a) => assert.ok(Math.abs(v - last[a]) <= s.steps[a], `${what}: slider ${a + 1} at ${v}, the log at ${last[a]}`));
      return last;
    };

    // one click on a slider's track (pointerdown, input, focus, pointerup, change)
    let at = await track(0, 0.1);
    await page.mouse.click(at.x, at.y);
    const p1 = await expectOps(1, 'a click on the track');
    assert.ok(p1[0] < p0[0] - 0.1, `the click moved axis 1: ${p0[0]} -> ${p1[0]}`);
    assert.deepEqual((await opLog(page))[0].type, 'slider');

    // a press on another slider's track, away from its thumb, and a drag from there: one
    // operation from its start to its end (the first slider's blur comes after the press)
    at = await track(1, 0.3);
    await page.mouse.move(at.x, at.y);
    await page.mouse.down();
    for (const f of [0.6, 0.75, 0.9]) await page.mouse.move((await track(1, f)).x, at.y, { steps: 4 });
    await page.mouse.up();
    const p2 = await expectOps(2, 'a drag');
    assert.ok(p2[1] > p1[1]);

    // a second click on the same track, right after the drag
    at = await track(1, 0.3);
    await page.mouse.click(at.x, at.y);
    await expectOps(3, 'a second click on a focused slider');

    // arrow keys on a slider: one operation each
    await page.keyboard.press('ArrowLeft');
    await page.keyboard.press('ArrowLeft');
    await page.keyboard.press('End');
    await expectOps(6, 'three keys on a slider');

    // grid clicks and the grid's keyboard
    await page.locator('.ed-cell[data-axis="2"][data-col="1"]').click();
    await expectOps(7, 'a grid click');
    await page.focus('.ed-cell[tabindex="0"]');
    await page.keyboard.press('ArrowUp');
    await page.keyboard.press('ArrowLeft'); // axis 2 is at its end: -1 is inside
    await page.keyboard.press('Enter');
    await expectOps(8, 'a grid pick by keyboard');

    // a track click and then at once a grid click: still two operations
    at = await track(2, 0.8);
    await page.mouse.click(at.x, at.y);
    await page.locator('.ed-cell[data-axis="0"][data-col="1"]').click();
    await expectOps(10, 'a track click, then a grid click');
    assert.deepEqual((await opLog(page)).slice(-2).map((o) => o.type), ['slider', 'grid']);

    // undo all the way returns to the start, on screen too
    let n = 10;
    while (!(await page.isDisabled('.ed-undo'))) {
      await page.click('.ed-undo');
      n++;
    }
    const back = await expectOps(n, 'undo to the start');
    assert.ok(close(back, p0, 1e-12), `undo ends at ${back}, the start was ${p0}`);
    assert.equal(n, 20, `one undo per operation: ${JSON.stringify((await opLog(page)).map((o) => [o.type, same(o.from, o.to)]))}`);
    assert.ok((await opLog(page)).every((o) => !same(o.from, o.to)), 'every operation changed the point');
    assert.deepEqual(errors, []);
  } finally {
    await page.close();
  }
});

test('cells beyond the box: grey, with the reason, never a broken image', { skip }, async () => {
  const space = await (await fetch(base + 'api/v1/space')).json();
  const at = space.centre.slice();
  at[0] = space.axes[0].min; // the low edge of axis 1: its two left cells are beyond the box
  const { page, errors } = await open(`?at=${at.join(',')}`);
  try {
    for (const col of [-2, -1]) {
      const cell = page.locator(`.ed-cell[data-axis="0"][data-col="${col}"]`);
      assert.ok(await cell.isDisabled());
      assert.equal(await cell.locator('img').isVisible(), false, 'no image, so no broken-image icon');
      assert.equal((await cell.locator('.ed-outside-note').textContent()).trim(), 'beyond the space');
      assert.match(await cell.getAttribute('aria-label'), /beyond the space/);
    }
    // every image shown has loaded; every cell shows an image or the reason
    const bad = await page.$$eval('.ed-cell', (cs) => cs.filter((c) => {
      const img = c.querySelector('img'), note = c.querySelector('.ed-outside-note');
      const imgShown = !img.hidden && img.getAttribute('src') && img.complete && img.naturalWidth > 0;
      return !imgShown === note.hidden;
    }).map((c) => `${c.dataset.axis}/${c.dataset.col}`));
    assert.deepEqual(bad, []);
    await page.screenshot({ path: path.join(SHOTS, 'editor-edge.png') });
    // clicking one does nothing
    await page.locator('.ed-cell[data-axis="0"][data-col="-2"]').click({ force: true });
    assert.equal((await opLog(page)).length, 0);
    // moving back inside brings the images back
    await page.locator('.ed-cell[data-axis="0"][data-col="2"]').click();
    await settled(page);
    assert.equal(await page.locator('.ed-cell[data-axis="0"][data-col="-1"] img').isVisible(), true);
    assert.deepEqual(errors, []);
  } finally {
    await page.close();
  }
});
