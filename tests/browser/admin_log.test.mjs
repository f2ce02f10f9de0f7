// admin_log.test.mjs: the dashboard shows the server's fallbacks and warnings:
// a batch the adaptive selector could not choose is marked as a random fallback
// with its reason, and the panel of recent server warnings and errors lists it,
// with a header badge, at a glance.
import { test, before, after } from 'node:test';
import { execFile } from 'node:child_process';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';
import { makeExperiment, startServer, admin, TOKEN, repo } from '../integration/admin_helpers.mjs';

let exp, srv, browser, userDir;

function simulate(base, args) {
  const bin = process.env.TRIAD_BIN || path.join(repo, 'build', 'triad');
  return new Promise((resolve, reject) => {
    execFile(bin, ['simulate', base, ...args], { timeout: 60000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => {
      if (err && err.code !== 1) return reject(new Error('simulate: ' + err.message + ' ' + stderr));
      try { resolve(JSON.parse(stdout)); } catch (e) { reject(new Error('simulate output: ' + stdout + stderr)); }
    });
  });
}

before(async () => {
  // λ so large that the first refit is all zero: batch 2 falls back to random.
  exp = makeExperiment({
    sampling: { selector: 'adaptive', batch_size: 8, responses_per_triplet: 1, max_iterations: 2,
      min_mean_info_gain: 0, lambda: 1e9, dimensions: 2, seed: 9 },
  });
  srv = await startServer(exp.cfgPath);
  const sim = await simulate(srv.base, ['--workers', '6', '--type', 'diligent', '--concurrency', '2', '--seed', '5', '--quiet']);
  assert.equal(sim.errors, 0, JSON.stringify(sim));
  for (let i = 0; ; i++) {
    const st = await (await admin(srv.base, 'status')).json();
    if (st.batches.length >= 2) break;
    assert.ok(i < 400, 'no batch 2');
    await new Promise((r) => setTimeout(r, 50));
  }
  userDir = fs.mkdtempSync(path.join(os.tmpdir(), 'triad-chromium-'));
  browser = await chromium.launchPersistentContext(userDir, {
    executablePath: '/usr/bin/chromium', headless: true, viewport: { width: 1280, height: 900 },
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

test('a fallback batch is marked with its reason; the warnings panel and badge show it', async () => {
  const page = await browser.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  await page.goto(srv.base + '/admin.html');
  await page.waitForSelector('#login:not([hidden])');
  await page.fill('#token', TOKEN);
  await page.click('#login-form button[type=submit]');
  await page.waitForSelector('body[data-loaded]');
  const row2 = page.locator('#batches-table tbody tr').nth(1);
  assert.match(await row2.textContent(), /random\s*fallback/);
  assert.match(await row2.textContent(), /adaptive step failed: .*fitted K is zero/);
  assert.equal(await page.locator('#batches-table tbody tr').nth(0).locator('.fallback').count(), 0);
  const items = await page.locator('#log-list li').allTextContents();
  assert.ok(items.some((t) => /warn/.test(t) && /fallback/.test(t)), items.join('\n'));
  assert.equal(await page.isVisible('#log-badge'), true);
  assert.match(await page.textContent('#log-badge'), /warning|error/);
  assert.match(await page.textContent('#log-summary'), /since the server started/);
  assert.deepEqual(errors, []);
  await page.close();
});
