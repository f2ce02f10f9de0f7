// match.js: the participant page of a matching study (match.html, paper
// §7.2). The server is the authority: GET /api/v1/match/sessions/{s}
// says which phase and trial come next; this page shows it, mounts the
// perceptual editor (editor.js) for each trial, and sends every grid click,
// slider move, undo and redo to the server as it happens, in order, one
// request at a time (operations made while one is in flight go together in
// the next). "Done" waits until every operation is acknowledged.
import { mountEditor } from './editor.js';

const API = 'api/v1/'; // relative: the page also works under a path prefix
const PREVIEW_ID = 'ASSIGNMENT_ID_NOT_AVAILABLE';
const RETRY_MS = [300, 1000, 2000, 4000, 8000, 8000];
const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);

function safeHttpUrl(s) {
  try {
    const u = new URL(s);
    return u.protocol === 'https:' || u.protocol === 'http:' ? u.href.replace(/\/+$/, '') : null;
  } catch (e) {
    return null;
  }
}

const store = (() => {
  for (const name of ['localStorage', 'sessionStorage']) {
    try {
      const s = window[name];
      s.setItem('triad:probe', '1');
      s.removeItem('triad:probe');
      return s;
    } catch (e) { /* next */ }
  }
  const m = new Map();
  return { getItem: (k) => (m.has(k) ? m.get(k) : null), setItem: (k, v) => m.set(k, String(v)) };
})();

// The same platforms as the triplet page (triad.js).
const who = (() => {
  const assignment = params.get('assignmentId');
  if (assignment) {
    return { platform: 'mturk', preview: assignment === PREVIEW_ID, worker_id: params.get('workerId') || '',
      assignment_id: assignment, hit_id: params.get('hitId') || '',
      turk_submit_to: safeHttpUrl(params.get('turkSubmitTo') || '') || '' };
  }
  if (params.get('PROLIFIC_PID')) {
    return { platform: 'prolific', preview: false, worker_id: params.get('PROLIFIC_PID'),
      assignment_id: params.get('SESSION_ID') || '', hit_id: params.get('STUDY_ID') || '', turk_submit_to: '' };
  }
  let id = params.get('worker_id') || store.getItem('triad:anonymous-id');
  if (!id) {
    const b = new Uint8Array(9);
    crypto.getRandomValues(b);
    id = 'anon-' + Array.from(b, (x) => x.toString(16).padStart(2, '0')).join('');
    store.setItem('triad:anonymous-id', id);
  }
  return { platform: 'none', preview: false, worker_id: id, assignment_id: '', hit_id: '', turk_submit_to: '' };
})();
const sessionKey = `triad:match:${who.worker_id}:${who.assignment_id}`;
let session = store.getItem(sessionKey);

function show(name) {
  for (const s of document.querySelectorAll('.mt-screen')) s.hidden = s.id !== 'screen-' + name;
  document.body.dataset.screen = name;
  const h = document.querySelector(`#screen-${name} h2`);
  if (h) h.focus({ preventScroll: true });
}

function fail(message, retry, title) {
  $('error-title').textContent = title || 'Something went wrong';
  $('error-text').textContent = message;
  $('error-retry').hidden = !retry;
  $('error-retry').onclick = retry;
  show('error');
}

class HttpError extends Error {
  constructor(status, body) {
    super(body?.error?.message || `HTTP ${status}`);
    this.status = status;
    this.code = body?.error?.code;
  }
}

async function call(method, path, body) {
  for (let attempt = 0; ; attempt++) {
    let res;
    try {
      res = await fetch(API + path, {
        method, headers: body ? { 'Content-Type': 'application/json' } : {},
        body: body ? JSON.stringify(body) : undefined, cache: 'no-store',
      });
    } catch (e) {
      if (attempt < RETRY_MS.length) { await new Promise((r) => setTimeout(r, RETRY_MS[attempt])); continue; }
      throw new Error('The server cannot be reached. Check your connection and try again.');
    }
    const data = await res.json().catch(() => null);
    if (res.ok) return data;
    if (res.status >= 500 && attempt < RETRY_MS.length) { await new Promise((r) => setTimeout(r, RETRY_MS[attempt])); continue; }
    throw new HttpError(res.status, data);
  }
}

// ---------- the trial: the editor and the operation queue ----------

let editor = null;
const T = { trial: null, seq: 0, queue: [], sending: false, ops: 0, step: 1 / 8, failed: null, drained: [] };

function saveState() {
  const el = $('save-state');
  if (T.failed) { el.textContent = 'Not saved'; el.classList.add('bad'); return; }
  el.classList.remove('bad');
  el.textContent = T.queue.length || T.sending ? 'Saving…' : T.ops ? 'Saved' : '';
}

async function pump() {
  if (T.sending || T.failed) return;
  T.sending = true;
  saveState();
  try {
    while (T.queue.length) {
      // Keep a request well under the server's 16 KiB body cap, whatever the dimensions.
      const per = 90 + 24 * (T.trial.current ? T.trial.current.length : 4);
      const batch = T.queue.slice(0, Math.max(1, Math.min(50, Math.floor(12000 / per))));
      const trialId = T.trial.id;
      const reply = await call('POST', `match/sessions/${session}/ops`, { trial_id: trialId, ops: batch });
      if (T.trial.id !== trialId) break;
      T.queue.splice(0, batch.length);
      T.ops = reply.next_seq;
    }
  } catch (e) {
    T.failed = e;
  }
  T.sending = false;
  saveState();
  if (!T.queue.length || T.failed) T.drained.splice(0).forEach((f) => f());
}

const drained = () => (T.queue.length || T.sending ? new Promise((r) => T.drained.push(r)) : Promise.resolve());

function onOperation(op) {
  if (op.type === 'step') { T.step = op.to; return; } // not an operation of the study: kept with the grid clicks
  const o = { seq: T.seq++, type: op.type, point: op.to, client_ms: Math.round((performance.timeOrigin + op.t) * 10) / 10 };
  if (op.type === 'grid') { o.axis = op.axis; o.col = op.column + 2; o.step = T.step; }
  if (op.type === 'slider') o.axis = op.axis;
  T.queue.push(o);
  pump();
}

async function showTrial(state) {
  const tr = state.trial;
  if (editor && T.trial && T.trial.id === tr.id) return; // already on it
  if (editor) editor.destroy();
  Object.assign(T, { trial: tr, seq: tr.next_seq, queue: [], sending: false, ops: 0, failed: null, drained: [] });
  const training = tr.kind === 'training';
  $('trial-title').textContent = training ? 'Practice' : `Trial ${tr.index} of ${tr.tasks_total}`;
  $('trial-prompt').textContent = tr.prompt;
  $('mt-progress').hidden = training;
  $('mt-progress').textContent = training ? '' : `${tr.index - 1} of ${tr.tasks_total} done`;
  $('trial-done').disabled = false;
  saveState();
  show('trial');
  const mount = $('editor');
  try {
    editor = await mountEditor(mount, {
      api: API + 'space', conditions: tr.condition === 3 ? 'sliders' : 'grid+sliders',
      target: { x: tr.target }, initial: tr.current, exportControls: false, spaceInfo: false, onOperation,
    });
  } catch (e) {
    fail('The editor cannot be shown: ' + e.message, () => location.reload());
  }
}

$('trial-done').addEventListener('click', async () => {
  const btn = $('trial-done');
  btn.disabled = true;
  if (editor) editor.flush(); // a slider operation under way is the last one
  await drained();
  if (T.failed) {
    fail('Your last edits could not be saved: ' + T.failed.message, () => location.reload());
    return;
  }
  // The point on screen, always: the server checks it against its last acknowledged
  // operation (or the start), so the recorded final point is the one the participant saw.
  const body = { trial_id: T.trial.id, client_ms: Math.round(performance.timeOrigin + performance.now()) };
  if (editor) body.point = editor.getPoint();
  try {
    render(await call('POST', `match/sessions/${session}/finish`, body));
  } catch (e) {
    btn.disabled = false;
    fail(e.message, () => refresh());
  }
});

// ---------- the other screens ----------

let introTimer = null;
function showIntro(state) {
  show('intro');
  const go = $('intro-go');
  const until = Date.now() + (state.intro_remaining_ms || 0);
  clearInterval(introTimer);
  const tick = () => {
    const left = Math.ceil((until - Date.now()) / 1000);
    go.disabled = left > 0;
    $('intro-wait').textContent = left > 0 ? `Please read this first (${left} s).` : '';
    if (left <= 0) clearInterval(introTimer);
  };
  tick();
  introTimer = setInterval(tick, 250);
}

$('intro-go').addEventListener('click', async () => {
  $('intro-go').disabled = true;
  try {
    render(await call('POST', `match/sessions/${session}/intro`, {}));
  } catch (e) {
    if (e.status === 425) refresh();
    else fail(e.message, () => refresh());
  }
});

const imageURL = (x, size) => `${API}space/image?x=${x.map(String).join(',')}&size=${size}`;

function showReview(state) {
  if (editor) { editor.destroy(); editor = null; }
  $('mt-progress').hidden = true;
  const list = $('review-list');
  if (list.dataset.session !== session) {
    list.replaceChildren();
    list.dataset.session = session;
    state.review.forEach((it, i) => {
      const li = document.createElement('li');
      li.dataset.trial = it.id;
      li.innerHTML = `<h3>Result ${i + 1}</h3><div class="mt-pair">` +
        `<figure><img alt="Your material" width="256" height="256"><figcaption>Yours</figcaption></figure>` +
        `<figure><img alt="The target" width="256" height="256"><figcaption>Target</figcaption></figure></div>` +
        `<fieldset class="mt-rating"><legend>How satisfied are you? (1-5)</legend></fieldset>`;
      const [mine, target] = li.querySelectorAll('img');
      mine.src = imageURL(it.final, 256);
      target.src = imageURL(it.target, 256);
      const fs = li.querySelector('fieldset');
      for (let r = 1; r <= 5; r++) {
        const label = document.createElement('label');
        label.innerHTML = `<input type="radio" name="rate-${it.id}" value="${r}"><span>${r}</span>`;
        label.querySelector('input').addEventListener('change', () => rate(it.id, r, fs));
        fs.append(label);
      }
      list.append(li);
    });
  }
  for (const it of state.review) {
    if (!it.rating) continue;
    const input = list.querySelector(`input[name="rate-${it.id}"][value="${it.rating}"]`);
    if (input) input.checked = true;
    list.querySelectorAll(`input[name="rate-${it.id}"]`).forEach((x) => { x.disabled = true; });
  }
  if (document.body.dataset.screen !== 'review') show('review');
}

async function rate(trialId, r, fs) {
  fs.querySelectorAll('input').forEach((x) => { x.disabled = true; });
  try {
    render(await call('POST', `match/sessions/${session}/rating`, { trial_id: trialId, rating: r }));
  } catch (e) {
    fail(e.message, () => refresh());
  }
}

function showDone(state) {
  if (editor) { editor.destroy(); editor = null; }
  $('mt-progress').hidden = true;
  const ok = state.outcome === 'accepted';
  $('done-title').textContent = ok ? 'Thank you!' : 'The study has ended';
  $('done-text').textContent = ok ? 'Your results have been recorded. Thank you for taking part!'
    : 'This session has ended (it was inactive for too long). Thank you for your time.';
  const code = state.completion_code ? String(state.completion_code) : '';
  if (who.platform === 'mturk' && ok) {
    const form = $('mturk-form');
    const base = who.turk_submit_to || safeHttpUrl(state.turk_submit_to || '') || 'https://www.mturk.com';
    form.action = base + '/mturk/externalSubmit';
    $('mturk-assignment').value = who.assignment_id;
    $('mturk-code').value = code;
    $('mturk-session').value = session || '';
    form.hidden = false;
  } else {
    $('done-code').hidden = !code;
    $('done-code-value').textContent = code;
    if (who.platform === 'prolific' && code) {
      $('done-prolific-link').href = 'https://app.prolific.com/submissions/complete?cc=' + encodeURIComponent(code);
      $('done-prolific').hidden = false;
    }
  }
  show('done');
}

function render(state) {
  if (state.phase !== 'intro') clearInterval(introTimer);
  if (state.phase === 'intro') showIntro(state);
  else if (state.phase === 'training' || state.phase === 'tasks') showTrial(state);
  else if (state.phase === 'review') showReview(state);
  else showDone(state);
}

async function refresh() {
  try {
    render(await call('GET', `match/sessions/${session}`));
  } catch (e) {
    if (e.status === 404 && e.code === 'unknown_session') {
      session = null;
      return start();
    }
    fail(e.message, () => refresh());
  }
}

// Before anything is recorded: the study's consent text (study.consent_file), and a
// repeat worker hears it before reading the consent. A reload with a session resumes.
async function start() {
  if (who.preview) {
    fail('This is a preview of the HIT. Accept the HIT to start the study.', null, 'Preview');
    return;
  }
  if (!who.worker_id) {
    fail('The link is missing the worker id.', null, 'Cannot start');
    return;
  }
  if (session) { refresh(); return; }
  const q = new URLSearchParams({ worker_id: who.worker_id });
  if (who.assignment_id) q.set('assignment_id', who.assignment_id);
  let st;
  try {
    st = await call('GET', 'study?' + q);
  } catch (e) {
    fail(e.message, () => start());
    return;
  }
  if (st.kind !== 'matching') {
    fail('This server does not run a matching study.', null, 'Cannot start');
    return;
  }
  if (st.taken_part) {
    fail('Our records show that you have already taken part in this study, which can be done only once. ' +
      'Thank you for your interest!', null, 'Already taken part');
    return;
  }
  if (typeof st.consent_html === 'string' && st.consent_html.trim()) $('consent-text').innerHTML = st.consent_html; // the page's CSP runs no scripts in it
  if (st.contact) $('consent-contact').textContent = 'If you have questions about the study, contact ' + st.contact + '.';
  $('declined-mturk').hidden = who.platform !== 'mturk';
  show('consent');
}

async function begin() {
  $('consent-yes').disabled = true;
  try {
    const r = await call('POST', 'match/sessions', { worker_id: who.worker_id, assignment_id: who.assignment_id || null,
      hit_id: who.hit_id || null, turk_submit_to: who.turk_submit_to || null });
    session = r.session;
    store.setItem(sessionKey, session);
  } catch (e) {
    const final = e.code === 'repeat_worker' || e.code === 'preview' || e.status === 404;
    fail(e.message, final ? null : () => begin(), final ? 'Cannot start' : null);
    return;
  } finally {
    $('consent-yes').disabled = false;
  }
  refresh();
}

$('consent-yes').addEventListener('click', begin);
$('consent-no').addEventListener('click', () => show('declined'));

start();
