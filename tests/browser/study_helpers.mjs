// study_helpers.mjs: what the browser tests of a researcher's own study share
// (study.test.mjs, nginx.test.mjs): a participant who plays a session in
// headless Chromium until the end, the questions step, or an error.
import assert from 'node:assert/strict';

export const ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];

export const waitScreen = (page, name) => page.waitForFunction((n) => document.body.dataset.screen === n, name);

/* The position pair to pick: the two equal images in training (or not, when
 * wrong), else the two alphabetically first stimuli. */
export function pick(srcs, wrong) {
  for (let i = 0; i < 3; i++) for (let j = i + 1; j < 3; j++) if (srcs[i] === srcs[j]) return wrong ? [i, 3 - i - j] : [i, j];
  return [0, 1, 2].sort((a, b) => (srcs[a] < srcs[b] ? -1 : 1)).slice(0, 2);
}

/* What a trial shows (stimulus ids by position), from the admin side: the
 * page's image URLs are opaque (server/README.md, Identity-free stimuli on
 * the wire). */
export async function truthOf(base, token, srcs) {
  const m = (srcs[0] || '').match(/api\/v1\/sessions\/([0-9a-f]+)\/trials\/([0-9a-f]+)\/images\/\d$/);
  if (!m) return srcs;
  const res = await fetch(`${base}api/v1/admin/sessions/${m[1]}/trials/${m[2]}`, { headers: { Authorization: 'Bearer ' + token } });
  assert.equal(res.status, 200, 'trial truth from the admin API');
  return (await res.json()).stimuli;
}

/* Plays until done, questions or error; returns what it saw. */
export async function play(page, { truth, shot, wrong = false, shots = '', onBreak } = {}) {
  const seen = { breaks: 0, trials: 0, timeLeft: [] };
  for (let n = 0; n < 60; n++) {
    const s = await (await page.waitForFunction(() => {
      const s = document.body.dataset.screen;
      if (s === 'trial') return document.getElementById('screen-trial').dataset.state === 'ready' ||
        document.getElementById('screen-trial').dataset.state === 'feedback' ? 'trial' : false;
      return ['done', 'error', 'questions', 'interlude', 'break'].includes(s) ? s : false;
    })).jsonValue();
    if (s === 'done' || s === 'error' || s === 'questions') return { ...seen, screen: s };
    if (s === 'interlude') { await page.click('#interlude-next'); await page.waitForFunction(() => document.body.dataset.screen !== 'interlude'); continue; }
    if (s === 'break') {
      seen.breaks++;
      if (onBreak) await onBreak();
      await page.click('#break-next');
      await page.waitForFunction(() => document.body.dataset.screen !== 'break');
      continue;
    }
    if ((await page.getAttribute('#screen-trial', 'data-state')) === 'feedback') {
      await page.click('#feedback-next');
      await page.waitForFunction(() => document.body.dataset.screen !== 'trial' ||
        document.getElementById('screen-trial').dataset.state !== 'feedback');
      continue;
    }
    const t = await page.evaluate(() => ({
      id: document.getElementById('screen-trial').dataset.trialId,
      phase: document.getElementById('screen-trial').dataset.phase,
      srcs: Array.from(document.querySelectorAll('#choices img'), (i) => i.getAttribute('src')),
      left: document.getElementById('time-left').hidden ? null : document.getElementById('time-left').textContent,
    }));
    seen.trials++;
    if (t.left) seen.timeLeft.push(t.left);
    for (const p of pick(await truth(t.srcs), wrong && t.phase === 'training')) await page.click(`#choices .choice[data-pos="${p}"]`);
    if (shots && seen.trials === 1) await shot(page, shots + '-selected');
    await page.click('#confirm');
    await page.waitForFunction((id) => document.body.dataset.screen !== 'trial' ||
      document.getElementById('screen-trial').dataset.trialId !== id ||
      document.getElementById('screen-trial').dataset.state === 'feedback', t.id);
    if (shots && seen.trials === 1 && (await page.getAttribute('#screen-trial', 'data-state')) === 'feedback') await shot(page, shots + '-feedback');
  }
  throw new Error('session did not end');
}

