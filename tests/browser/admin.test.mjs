// admin.test.mjs: the dashboard in headless Chromium against a real
// `triad serve` with sessions played over HTTP first: the token prompt, a
// refused token, the panels with data (charts drawn: canvas pixels not
// blank), the honest empty panels, a real download, auto-refresh, and a
// phone-width layout; then against a second server that `triad simulate`
// drove through adaptive batches to converged with a final λ
// cross-validation: every plot drawn, the scatter with its thumbnails, the
// final embedding downloaded. Screenshots go to build/screenshots/.
import { test, before, after } from 'node:test';
import { execFile } from 'node:child_process';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';
import { makeExperiment, startServer, playSession, parseCsv, admin, TOKEN, repo } from '../integration/admin_helpers.mjs';

const shots = path.join(repo, 'build', 'screenshots');
let exp, srv, browser, userDir;

before(async () => {
  fs.mkdirSync(shots, { recursive: true });
  exp = makeExperiment();
  srv = await startServer(exp.cfgPath);
  await playSession(srv.base, 'B-GOOD-1', 'good');
  await playSession(srv.base, 'B-TRAIN', 'bad_training');
  await playSession(srv.base, 'B-GOOD-2', 'good');
  await playSession(srv.base, 'B-INCONS', 'inconsistent');
  userDir = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-chromium-'));
  browser = await chromium.launchPersistentContext(userDir, {
    executablePath: '/usr/bin/chromium', headless: true, acceptDownloads: true,
    viewport: { width: 1280, height: 900 },
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
});

after(async () => {
  if (browser) await browser.close();
  if (srv) await srv.stop();
  if (exp) exp.cleanup();
  if (userDir) fs.rmSync(userDir, { recursive: true, force: true });
});

// Whether a canvas has any pixel that is not transparent or white.
async function canvasInked(page, selector) {
  return page.$$eval(selector, (canvases) => canvases.some((c) => {
    if (!c.width || !c.height) return false;
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    for (let i = 0; i < d.length; i += 4)
      if (d[i + 3] > 0 && (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200)) return true;
    return false;
  }));
}

async function signIn(page, token, base = srv.base) {
  await page.goto(base + '/admin.html');
  await page.waitForSelector('#login:not([hidden])');
  await page.fill('#token', token);
  await page.click('#login-form button[type=submit]');
}

test('a wrong token is refused and the prompt says so', async () => {
  const page = await browser.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  await signIn(page, 'wrong-token-wrong-token');
  await page.waitForFunction(() => document.getElementById('login-error').textContent.length > 0);
  assert.equal(await page.isVisible('#dashboard'), false);
  assert.match(await page.textContent('#login-error'), /token/i);
  assert.equal(await page.evaluate(() => sessionStorage.getItem('triad.admin.token')), null);
  assert.deepEqual(errors, []);
  await page.close();
});

test('the dashboard loads, draws its charts, and downloads an export', async () => {
  const page = await browser.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error' && !/404/.test(m.text())) errors.push(m.text()); });
  await signIn(page, TOKEN);
  await page.waitForSelector('body[data-loaded]');
  assert.equal(await page.isVisible('#dashboard'), true);
  assert.equal(await page.evaluate(() => sessionStorage.getItem('triad.admin.token')), TOKEN);

  // Summary and state.
  assert.match(await page.textContent('#exp-name'), /admin-test/);
  assert.match(await page.textContent('#state-badge'), /running/);
  assert.equal((await page.textContent('#stat-batch')).trim(), '1 of 3');
  assert.equal((await page.textContent('#stat-participants')).trim(), '4');
  assert.match(await page.textContent('#stat-responses'), /^12 \/ 60$/);
  assert.match(await page.textContent('#stat-eta'), /h|min/);
  // a triplet study: its panels, not the matching study's
  for (const sel of ['#stat-responses', '#h-batches', '#h-funnel', '#parts-table']) assert.equal(await page.isVisible(sel), true, sel);
  assert.equal(await page.isVisible('#match-card'), false);

  // Batch table, funnel, participant table.
  assert.equal(await page.locator('#batches-table tbody tr').count(), 1);
  const funnel = await page.textContent('#funnel');
  assert.match(funnel, /started\s*4/);
  assert.match(funnel, /failed training\s*1 · 25%/);
  assert.match(funnel, /rejected at validation\s*1 · 25%/);
  assert.match(funnel, /accepted\s*2 · 50%/);
  assert.equal(await page.locator('#parts-table tbody tr').count(), 4);
  assert.match(await page.textContent('#parts-table'), /below the minimum/);

  // The collection chart is drawn (uPlot canvas with ink on it).
  await page.waitForSelector('#chart-time canvas');
  assert.equal(await canvasInked(page, '#chart-time canvas'), true);

  // A random-selector run whose batch 1 is still open: no IG, no fit yet;
  // empty panels that say why (the refit comes when batch 1 completes), no
  // made-up plot.
  assert.equal(await page.locator('#chart-ig canvas').count(), 0);
  assert.equal(await page.locator('#chart-err canvas').count(), 0);
  assert.match(await page.textContent('#chart-ig-empty'), /random selector draws every batch at random/);
  assert.match(await page.textContent('#chart-err-empty'), /the first comes with the refit when batch 1 completes/);
  assert.match(await page.textContent('#emb-empty'), /the first one is fitted when batch 1 completes/);
  assert.equal(await page.isVisible('#emb-x'), false, 'no axis controls without an embedding');
  assert.match(await page.textContent('#chart-lambda-empty'), /No λ cross-validation/);
  // No figure exists yet: its buttons are disabled and say what they wait for.
  for (const kind of ['embedding', 'cv', 'convergence']) {
    const b = page.locator(`button[data-dl^="figures/${kind}."]`).first();
    assert.equal(await b.isDisabled(), true, kind);
    assert.match(await b.getAttribute('title'), /^No .* yet/, kind);
  }

  await page.screenshot({ path: path.join(shots, 'admin-desktop.png'), fullPage: true });

  // A download: the cleaned responses CSV, fetched with the token.
  const [dl] = await Promise.all([
    page.waitForEvent('download'),
    page.click('button[data-dl="export/responses.csv?cleaned=1"]'),
  ]);
  assert.match(dl.suggestedFilename(), /responses-cleaned\.csv$/);
  const file = path.join(exp.dir, 'dl.csv');
  await dl.saveAs(file);
  const csv = parseCsv(fs.readFileSync(file, 'utf8'));
  assert.equal(csv.header[0], 'session');
  assert.equal(csv.rows.length, 12);
  await page.waitForFunction(() => /Downloaded/.test(document.getElementById('dl-status').textContent));

  // The Prolific approvals and the questions' answers (README step 10).
  for (const f of ['prolific', 'questions']) {
    const [d] = await Promise.all([page.waitForEvent('download'), page.click(`button[data-dl="export/${f}.csv"]`)]);
    assert.match(d.suggestedFilename(), new RegExp(`${f}\\.csv$`));
    const p = path.join(exp.dir, `dl-${f}.csv`);
    await d.saveAs(p);
    assert.match(fs.readFileSync(p, 'utf8'), f === 'prolific' ? /^participant_id,submission_id/ : /^session,worker_id/);
  }

  // The backup too (binary).
  const [bk] = await Promise.all([page.waitForEvent('download'), page.click('button[data-dl="export/backup.db"]')]);
  const bkFile = path.join(exp.dir, 'dl.db');
  await bk.saveAs(bkFile);
  assert.equal(fs.readFileSync(bkFile).subarray(0, 15).toString('latin1'), 'SQLite format 3');

  assert.deepEqual(errors, []);
  await page.close();
});

test('auto-refresh picks up new participants', async () => {
  const page = await browser.newPage();
  await signIn(page, TOKEN);
  await page.waitForSelector('body[data-loaded]');
  await page.selectOption('#refresh-interval', '5');
  const before = await page.getAttribute('body', 'data-loaded');
  await playSession(srv.base, 'B-LATE', 'good');
  await page.waitForFunction((b) => document.body.getAttribute('data-loaded') !== b, before, { timeout: 15000 });
  await page.waitForFunction(() => document.getElementById('stat-participants').textContent.trim() === '5');
  // The token survives a reload of the tab (sessionStorage), and sign-out forgets it.
  await page.reload();
  await page.waitForSelector('body[data-loaded]');
  assert.equal(await page.isVisible('#dashboard'), true);
  await page.click('#sign-out');
  assert.equal(await page.isVisible('#login'), true);
  assert.equal(await page.evaluate(() => sessionStorage.getItem('triad.admin.token')), null);
  await page.close();
});

test('phone width: the panels stack and nothing overflows sideways', async () => {
  const page = await browser.newPage();
  await page.setViewportSize({ width: 390, height: 844 });
  await signIn(page, TOKEN);
  await page.waitForSelector('body[data-loaded]');
  await page.waitForSelector('#chart-time canvas');
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  assert.ok(overflow <= 0, 'horizontal overflow of ' + overflow + ' px');
  await page.screenshot({ path: path.join(shots, 'admin-phone.png'), fullPage: true });
  await page.close();
});

// `triad simulate` against base; resolves with its JSON summary.
function simulate(base, args) {
  const bin = process.env.TRIAD_BIN || path.join(repo, 'build', 'triad');
  return new Promise((resolve, reject) => {
    execFile(bin, ['simulate', base, ...args], { timeout: 60000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => {
      if (err && err.code !== 1) return reject(new Error('simulate: ' + err.message + ' ' + stderr));
      try { resolve(JSON.parse(stdout)); } catch (e) { reject(new Error('simulate output: ' + stdout + stderr)); }
    });
  });
}

test('an adaptive run to converged: IG, errors, scatter with thumbnails, lambda curve, final embedding download', async () => {
  const ax = makeExperiment({
    sampling: { selector: 'adaptive', batch_size: 6, responses_per_triplet: 2, max_iterations: 3,
      min_mean_info_gain: 0, lambda: 1, dimensions: 2, seed: 9, final_cv: true },
  });
  const asrv = await startServer(ax.cfgPath);
  const page = await browser.newPage();
  try {
    const sim = await simulate(asrv.base, ['--workers', '14', '--type', 'diligent', '--concurrency', '2', '--seed', '5', '--quiet']);
    assert.equal(sim.errors, 0, JSON.stringify(sim));
    // The final fit (with its cross-validation) runs after the last batch: wait for it.
    for (let i = 0; ; i++) {
      const st = await (await admin(asrv.base, 'status')).json();
      if (st.experiment.state === 'converged') break;
      assert.ok(i < 2400, 'the experiment did not converge');
      await new Promise((r) => setTimeout(r, 50));
    }
    // Converged means the final fit is stored: its λ curve must be there.
    const conv = await (await admin(asrv.base, 'convergence')).json();
    if (!conv.lambda_cv) {
      const st = await (await admin(asrv.base, 'status')).json();
      assert.fail('the final fit stored no λ cross-validation curve; server log: ' + JSON.stringify(st.server_log));
    }
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await signIn(page, TOKEN, asrv.base);
    await page.waitForSelector('body[data-loaded]');
    assert.match(await page.textContent('#state-badge'), /converged/);
    assert.equal((await page.textContent('#stat-eta')).trim(), 'done');
    assert.equal(await page.locator('#batches-table tbody tr').count(), 3);
    assert.match(await page.textContent('#batches-table tbody tr:nth-child(2)'), /adaptive/);

    // Mean IG (batches 2 and 3), training error after every batch and the
    // final held-out error, the lambda curve: all drawn, no empty notes.
    for (const id of ['chart-ig', 'chart-err', 'chart-lambda']) {
      await page.waitForSelector('#' + id + ' canvas', { timeout: 90000 });
      assert.equal(await canvasInked(page, '#' + id + ' canvas'), true, id);
      assert.equal(await page.isVisible('#' + id + '-empty'), false, id);
    }
    assert.match(await page.textContent('#err-meta'), /final fit after batch 3 at λ = \d+.*held-out error \d/);
    assert.match(await page.textContent('#lambda-meta'), /10 random 4:1 splits.*chosen λ = \d+ \(dashed, one-standard-error rule\)/);

    // The scatter: 6 stimuli, each drawn as its thumbnail.
    await page.waitForFunction(() => document.getElementById('emb-canvas').getAttribute('data-thumbnails') === '6');
    assert.equal(await page.getAttribute('#emb-canvas', 'data-points'), '6');
    assert.equal(await canvasInked(page, '#emb-canvas'), true);
    assert.match(await page.textContent('#emb-meta'), /6 stimuli, 2-D, final fit after batch 3/);
    await page.selectOption('#emb-which', 'final');
    assert.match(await page.textContent('#emb-meta'), /final fit after batch 3/);
    await page.screenshot({ path: path.join(shots, 'admin-adaptive.png'), fullPage: true });

    // The figures exist now: enabled, named after the experiment, and the
    // embedding a square map (6 x 6 in at 300 dpi).
    assert.equal(await page.isDisabled('button[data-dl="figures/embedding.png"]'), false);
    assert.equal(await page.isDisabled('button[data-dl="figures/convergence.pdf"]'), false);
    const [fig] = await Promise.all([page.waitForEvent('download'), page.click('button[data-dl="figures/embedding.png"]')]);
    assert.equal(fig.suggestedFilename(), 'admin-test-embedding.png');
    const figFile = path.join(ax.dir, 'emb.png');
    await fig.saveAs(figFile);
    const png = fs.readFileSync(figFile);
    assert.deepEqual([png.readUInt32BE(16), png.readUInt32BE(20)], [1800, 1800]);

    // The final embedding, downloaded with the token: one row per stimulus.
    const [dl] = await Promise.all([
      page.waitForEvent('download'),
      page.click('button[data-dl="export/embedding.csv?which=final"]'),
    ]);
    assert.match(dl.suggestedFilename(), /embedding-final\.csv$/);
    const file = path.join(ax.dir, 'emb.csv');
    await dl.saveAs(file);
    const csv = parseCsv(fs.readFileSync(file, 'utf8').trim());
    assert.deepEqual(csv.header, ['id', 'index', 'dim_1', 'dim_2']);
    assert.deepEqual(csv.rows.map((r) => r.id), ['s0', 's1', 's2', 's3', 's4', 's5']);
    assert.ok(csv.rows.every((r) => Number.isFinite(Number(r.dim_1)) && Number.isFinite(Number(r.dim_2))));
    assert.deepEqual(errors, []);
  } finally {
    await page.close();
    await asrv.stop();
    ax.cleanup();
  }
});
