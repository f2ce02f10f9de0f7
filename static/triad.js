/* triad.js: the participant page's behaviour (plain JS, no framework).
 *
 * The server is the authority (issue 2 §4): it decides which trial comes next,
 * refuses answers sent before `delay_ms`, and decides the outcome. The page
 * shows what GET /trial says, keeps the choices disabled for enable_after_ms
 * after all three images have loaded, and posts the chosen positions.
 *
 * Query parameters:
 *   MTurk:    workerId, assignmentId, hitId, turkSubmitTo
 *             (assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE is the HIT preview)
 *   Prolific: PROLIFIC_PID, STUDY_ID, SESSION_ID
 *   other:    worker_id (optional; else a random id kept in this browser)
 *   any:      key (the study's entry key, when the config sets access.entry_key)
 * The session id is kept in localStorage, so a reload resumes the same trial.
 */
'use strict';

(function () {
  const API = 'api/v1/'; // relative, so the page also works under a path prefix
  const PREVIEW_ID = 'ASSIGNMENT_ID_NOT_AVAILABLE';
  const RETRY_DELAYS_MS = [500, 1000, 2000, 4000, 8000, 8000]; // then ask the participant

  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(location.search);

  /* ---------- who is taking part ---------- */

  function safeHttpUrl(s) {
    try {
      const u = new URL(s);
      return u.protocol === 'https:' || u.protocol === 'http:' ? u.href.replace(/\/+$/, '') : null;
    } catch (e) {
      return null;
    }
  }

  const store = (() => {
    // A cross-site iframe (MTurk) may have no localStorage: fall back step by step.
    for (const name of ['localStorage', 'sessionStorage']) {
      try {
        const s = window[name];
        s.setItem('triad:probe', '1');
        s.removeItem('triad:probe');
        return s;
      } catch (e) { /* try the next one */ }
    }
    const mem = new Map();
    return { getItem: (k) => (mem.has(k) ? mem.get(k) : null), setItem: (k, v) => mem.set(k, String(v)), removeItem: (k) => mem.delete(k) };
  })();

  function randomId() {
    const b = new Uint8Array(9);
    crypto.getRandomValues(b);
    return Array.from(b, (x) => x.toString(16).padStart(2, '0')).join('');
  }

  const who = (() => {
    const assignment = params.get('assignmentId');
    if (assignment) {
      return {
        platform: 'mturk',
        preview: assignment === PREVIEW_ID,
        worker_id: params.get('workerId') || '',
        assignment_id: assignment,
        hit_id: params.get('hitId') || '',
        turk_submit_to: safeHttpUrl(params.get('turkSubmitTo') || '') || '',
      };
    }
    if (params.get('PROLIFIC_PID')) {
      return {
        platform: 'prolific', preview: false, worker_id: params.get('PROLIFIC_PID'),
        assignment_id: params.get('SESSION_ID') || '', hit_id: params.get('STUDY_ID') || '', turk_submit_to: '',
      };
    }
    let id = params.get('worker_id') || store.getItem('triad:anonymous-id');
    if (!id) {
      id = 'anon-' + randomId();
      store.setItem('triad:anonymous-id', id);
    }
    return { platform: 'none', preview: false, worker_id: id, assignment_id: '', hit_id: '', turk_submit_to: '' };
  })();
  document.body.classList.toggle('is-mturk', who.platform === 'mturk');

  const sessionKey = 'triad:session:' + who.worker_id + ':' + who.assignment_id;

  /* ---------- screens ---------- */

  function show(name) {
    for (const s of document.querySelectorAll('.screen')) s.hidden = s.id !== 'screen-' + name;
    document.body.dataset.screen = name;
    const h = document.querySelector('#screen-' + name + ' h2');
    if (h && name !== 'trial') h.focus({ preventScroll: true });
  }

  function setProgress(trial) {
    const done = Math.max(0, Number(trial.index) || 0);
    const total = Math.max(1, Number(trial.total) || 1);
    const pct = Math.min(100, Math.round((100 * done) / total));
    $('progress').hidden = false;
    $('progress-fill').style.width = pct + '%';
    $('progress-bar').setAttribute('aria-valuenow', String(pct));
    const what = trial.phase === 'training' ? 'Practice' : 'Question';
    $('progress-label').textContent = what + ' ' + Math.min(done + 1, total) + ' of ' + total;
  }

  /* The error screen. retry: what "Try again" does; null for a final answer
   * (then title replaces "Something went wrong" and there is no button). */
  function fail(message, retry, title) {
    $('error-title').textContent = title || 'Something went wrong';
    $('error-text').textContent = message;
    $('error-retry').hidden = !retry;
    $('error-retry').onclick = retry ? () => { show('loading'); retry(); } : null;
    show('error');
  }

  /* ---------- the API ---------- */

  class ApiError extends Error {
    constructor(status, code, message) {
      super(message || code || ('HTTP ' + status));
      this.status = status;
      this.code = code || '';
    }
  }

  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

  /* One request; throws ApiError for any error reply ({"error":{code,message}}
   * or not), TypeError for a network failure. */
  async function request(method, path, body) {
    const init = { method, headers: { Accept: 'application/json' }, cache: 'no-store' };
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    const res = await fetch(API + path, init);
    let data = null;
    try { data = await res.json(); } catch (e) { data = null; }
    if (!res.ok) {
      const err = data && data.error ? data.error : {};
      throw new ApiError(res.status, err.code, err.message);
    }
    return data || {};
  }

  const retryable = (e) => e instanceof TypeError || (e instanceof ApiError && (e.status >= 500 || e.status === 429 || e.status === 408));

  /* request() with retries and backoff, for idempotent calls only (GETs and
   * answers, which the server de-duplicates). */
  async function requestRetry(method, path, body) {
    for (let attempt = 0; ; attempt++) {
      try {
        const data = await request(method, path, body);
        if (attempt) status('');
        return data;
      } catch (e) {
        if (!retryable(e) || attempt >= RETRY_DELAYS_MS.length) throw e;
        status('Connection problem, retrying…');
        await sleep(RETRY_DELAYS_MS[attempt]);
      }
    }
  }

  function status(text) { $('status').textContent = text; }

  function describe(e) {
    if (e instanceof TypeError) return 'The server cannot be reached. Please check your connection.';
    if (e instanceof ApiError) return e.message + (e.code ? ' (' + e.code + ')' : '');
    return String(e && e.message ? e.message : e);
  }

  /* ---------- session ---------- */

  let session = store.getItem(sessionKey);
  let lastPhase = null;

  async function startSession() {
    const body = { worker_id: who.worker_id };
    for (const k of ['assignment_id', 'hit_id', 'turk_submit_to']) if (who[k]) body[k] = who[k];
    if (params.get('key')) body.entry_key = params.get('key');
    try {
      // With an assignment id the server resumes the same worker's session, so a retry
      // after a lost reply is safe; without one it would look like a repeat worker.
      const data = body.assignment_id ? await requestRetry('POST', 'sessions', body)
        : await request('POST', 'sessions', body);
      session = String(data.session);
      store.setItem(sessionKey, session);
      await nextTrial();
    } catch (e) {
      if (e instanceof ApiError && e.status >= 400 && e.status < 500) {
        if (e.code === 'repeat_worker' || (e.status === 409 && !e.code)) {
          fail('Our records show that you have already taken part in this study, which can be done only once. ' +
            'Thank you for your interest!', null, 'Already taken part');
        } else if (e.code === 'entry_key') {
          fail('This link is not complete. Please open the study again from the link you were given, ' +
            'exactly as it is.', null, 'Incomplete study link');
        } else if (e.code === 'rate_limited') {
          fail('Too many sessions were started from your network just now. Please try again later.', startSession);
        } else if (e.code === 'experiment_finished' || e.status === 410) {
          fail('This study has collected all the answers it needs and takes no more participants. ' +
            'Thank you for your interest!', null, 'The study is complete');
        } else {
          fail(describe(e), startSession);
        }
      } else {
        fail(describe(e), startSession);
      }
    }
  }

  function forgetSession() {
    store.removeItem(sessionKey);
    session = null;
  }

  async function nextTrial() {
    let data;
    try {
      data = await requestRetry('GET', 'sessions/' + encodeURIComponent(session) + '/trial');
    } catch (e) {
      if (e instanceof ApiError && e.status === 404) {
        forgetSession();
        fail('This session is no longer known to the server. You can start again.', () => show('consent'));
      } else {
        fail(describe(e), nextTrial);
      }
      return;
    }
    if (data.state === 'done' || !data.trial) {
      showDone(data);
      return;
    }
    const trial = data.trial;
    if (lastPhase === 'training' && trial.phase !== 'training') { // the answer reply did not say
      lastPhase = trial.phase;
      interlude(() => showTrial(trial), trial.total);
      return;
    }
    lastPhase = trial.phase;
    showTrial(trial);
  }

  /* Between training and experiment. Shown before the first experiment trial
   * is fetched, so its served time does not include the reading. */
  function interlude(then, total) {
    $('progress').hidden = true;
    $('interlude-count').textContent = total ? 'There are ' + total + ' questions.' : '';
    show('interlude');
    $('interlude-next').focus({ preventScroll: true }); // Enter continues
    $('interlude-next').onclick = () => { $('interlude-next').onclick = null; then(); };
  }

  /* After an answer: the next trial, or first the interlude if the reply says
   * the experiment starts now. */
  function advance(reply) {
    if (lastPhase === 'training' && reply && reply.state === 'experiment') {
      lastPhase = 'experiment';
      interlude(nextTrial, 0);
      return;
    }
    nextTrial();
  }

  /* ---------- a trial ---------- */

  const buttons = Array.from(document.querySelectorAll('#choices .choice'));
  const T = {
    trial: null,     // the trial being shown
    selected: [],    // chosen positions, oldest first
    enabled: false,  // the delay has passed
    busy: false,     // an answer is on its way
    feedback: false, // a training answer's feedback is shown
    shownAt: 0,      // performance.now() when all three images had loaded
    timer: 0,
  };

  function loadImage(img, url) {
    return new Promise((resolve, reject) => {
      img.onload = () => resolve();
      img.onerror = () => reject(new Error('image'));
      img.src = url;
      if (img.complete && img.naturalWidth) resolve();
    });
  }

  async function showTrial(trial) {
    clearInterval(T.timer);
    T.trial = trial;
    T.selected = [];
    T.enabled = false;
    T.busy = false;
    T.feedback = false;
    const screen = $('screen-trial');
    screen.dataset.trialId = String(trial.id);
    screen.dataset.phase = trial.phase;
    screen.dataset.state = 'loading';
    $('trial-title').textContent = (trial.phase === 'training' ? 'Practice ' : 'Question ') + ((Number(trial.index) || 0) + 1);
    $('feedback-text').hidden = true;
    $('feedback-next').hidden = true;
    $('prompt').hidden = false;
    $('confirm').hidden = false;
    status('');
    setProgress(trial);
    renderChoices();
    show('trial');
    $('countdown').hidden = false;
    $('countdown-text').textContent = 'Loading the pictures…';
    $('countdown-fill').style.width = '100%';
    try {
      const imgs = buttons.map((b) => b.querySelector('img'));
      await Promise.all(imgs.map((img, i) => loadImage(img, trial.images[i])));
      // Decoded too, so the three appear in the same frame when 'loading' ends.
      await Promise.all(imgs.map((img) => (img.decode ? img.decode().catch(() => {}) : null)));
    } catch (e) {
      fail('A picture could not be loaded. Please check your connection and try again.', () => showTrial(trial));
      return;
    }
    if (T.trial !== trial) return;
    T.shownAt = performance.now();
    countdown(trial, Math.max(0, Number(trial.enable_after_ms) || 0));
  }

  /* Keeps the choices disabled for ms, with a visible countdown (§4's delay). */
  function countdown(trial, ms) {
    clearInterval(T.timer);
    T.enabled = false;
    $('screen-trial').dataset.state = 'waiting';
    renderChoices();
    const end = performance.now() + ms;
    const tick = () => {
      if (T.trial !== trial) { clearInterval(T.timer); return; }
      const left = end - performance.now();
      if (left <= 0) {
        clearInterval(T.timer);
        $('countdown').hidden = true;
        T.enabled = true;
        $('screen-trial').dataset.state = 'ready';
        renderChoices();
        // No automatic focus on a picture: a focus ring on one of them would draw the eye.
        if (!buttons.includes(document.activeElement)) $('trial-title').focus({ preventScroll: true });
        return;
      }
      $('countdown').hidden = false;
      $('countdown-text').textContent = 'Look carefully… choices unlock in ' + Math.ceil(left / 1000);
      $('countdown-fill').style.width = (ms ? (100 * left) / ms : 0) + '%';
    };
    tick();
    if (!T.enabled) T.timer = setInterval(tick, 100);
  }

  function renderChoices() {
    const open = T.enabled && !T.busy && !T.feedback;
    buttons.forEach((b, i) => {
      const on = T.selected.includes(i);
      b.disabled = !open;
      b.setAttribute('aria-pressed', on ? 'true' : 'false');
      b.classList.toggle('selected', on);
      b.classList.remove('correct', 'wrong');
    });
    $('confirm').disabled = !(open && T.selected.length === 2);
    $('prompt').innerHTML = T.selected.length === 2
      ? 'Press <strong>Confirm</strong> (or <kbd>Enter</kbd>) to continue.'
      : 'Select the <strong>two</strong> pictures that look most alike.';
  }

  function toggle(pos) {
    if (!T.enabled || T.busy || T.feedback) return;
    const at = T.selected.indexOf(pos);
    if (at >= 0) T.selected.splice(at, 1);
    else {
      T.selected.push(pos);
      if (T.selected.length > 2) T.selected.shift(); // a third pick replaces the oldest
    }
    renderChoices();
  }

  async function confirm() {
    if (!T.enabled || T.busy || T.selected.length !== 2) return;
    const trial = T.trial;
    const pair = T.selected.slice().sort((a, b) => a - b);
    // Response time: from all three pictures shown to the confirmation.
    const body = { trial_id: trial.id, pair, rt_ms: Math.max(1, Math.round(performance.now() - T.shownAt)) };
    T.busy = true;
    renderChoices();
    let reply;
    for (let early = 0; ; early++) {
      try {
        reply = await requestRetry('POST', 'sessions/' + encodeURIComponent(session) + '/answer', body);
        break;
      } catch (e) {
        if (e instanceof ApiError && e.code === 'too_early' && early < 5) {
          // Our clock ran ahead of the server's: wait a little and send the same answer again.
          status('Just a moment…');
          await sleep(500);
          continue;
        }
        T.busy = false;
        if (e instanceof ApiError && e.status === 409) { // not the current trial any more: resync
          status('');
          nextTrial();
          return;
        }
        if (e instanceof ApiError && e.status === 404) {
          forgetSession();
          fail('This session is no longer known to the server. You can start again.', () => show('consent'));
          return;
        }
        renderChoices();
        status('Your answer could not be sent: ' + describe(e) + ' Press Confirm to try again.');
        return;
      }
    }
    status('');
    if (trial.phase === 'training' && typeof reply.correct === 'boolean') {
      showFeedback(reply, pair);
      return;
    }
    advance(reply);
  }

  /* Training feedback (§4's practice): the verdict where the prompt was, the
   * right pair in green, Continue where Confirm was, so nothing moves. */
  function showFeedback(reply, pair) {
    T.feedback = true;
    $('screen-trial').dataset.state = 'feedback';
    renderChoices();
    const right = Array.isArray(reply.correct_pair) ? reply.correct_pair : null;
    buttons.forEach((b, i) => {
      b.classList.remove('selected'); // green and red say it now
      if (reply.correct ? pair.includes(i) : right && right.includes(i)) b.classList.add('correct');
      else if (!reply.correct && pair.includes(i)) b.classList.add('wrong');
    });
    const text = $('feedback-text');
    text.classList.toggle('is-correct', reply.correct);
    text.classList.toggle('is-wrong', !reply.correct);
    text.textContent = reply.correct
      ? 'Correct! Those two are the most alike.'
      : right ? 'Not quite: the two in green are the most alike.' : 'Not quite: look again at which two are most alike.';
    $('prompt').hidden = true;
    text.hidden = false;
    $('confirm').hidden = true;
    $('feedback-next').hidden = false;
    $('feedback-next').focus({ preventScroll: true });
    $('feedback-next').onclick = () => {
      if (!T.feedback) return; // a second click while the next trial loads
      T.feedback = false;
      advance(reply);
    };
  }

  buttons.forEach((b, i) => b.addEventListener('click', () => toggle(i)));
  $('confirm').addEventListener('click', confirm);

  document.addEventListener('keydown', (ev) => {
    if (document.body.dataset.screen !== 'trial' || ev.altKey || ev.ctrlKey || ev.metaKey) return;
    if (T.feedback) {
      if (ev.key === 'Enter') { ev.preventDefault(); $('feedback-next').click(); }
      return;
    }
    if (ev.key === '1' || ev.key === '2' || ev.key === '3') {
      ev.preventDefault();
      toggle(Number(ev.key) - 1);
    } else if (ev.key === 'Enter') {
      ev.preventDefault(); // not also a click on the focused picture
      confirm();
    } else if (ev.key === 'Escape') {
      if (T.enabled && !T.busy) { T.selected = []; renderChoices(); }
    }
  }, true);

  /* ---------- the end ---------- */

  const OUTCOME_TEXT = {
    accepted: 'Your answers have been recorded. Thank you for taking part!',
    rejected_training: 'Too many of the practice questions were answered wrongly, so the study ends here. Thank you for your time.',
    rejected_validation: 'Thank you for taking part. Some repeated questions were answered differently the second time, so your answers may not be used.',
  };

  function showDone(data) {
    clearInterval(T.timer);
    const outcome = data.outcome || 'accepted';
    $('progress').hidden = true;
    $('done-title').textContent = outcome === 'accepted' ? 'Thank you!' : 'The study has ended';
    $('done-text').textContent = OUTCOME_TEXT[outcome] || 'The study has ended. Thank you for taking part.';
    const code = data.completion_code ? String(data.completion_code) : '';
    $('screen-done').dataset.outcome = outcome;
    if (who.platform === 'mturk') {
      const form = $('mturk-form');
      const base = who.turk_submit_to || safeHttpUrl(data.turk_submit_to || '') || 'https://www.mturk.com';
      form.action = base + '/mturk/externalSubmit';
      $('mturk-assignment').value = who.assignment_id;
      $('mturk-outcome').value = outcome;
      $('mturk-code').value = code;
      $('mturk-session').value = session || '';
      form.hidden = false;
      $('done-code').hidden = true;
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

  $('done-copy').addEventListener('click', async () => {
    try {
      await navigator.clipboard.writeText($('done-code-value').textContent);
      $('done-copy').textContent = 'Copied';
    } catch (e) {
      const r = document.createRange();
      r.selectNodeContents($('done-code-value'));
      getSelection().removeAllRanges();
      getSelection().addRange(r);
    }
  });

  /* ---------- preview, consent, instructions ---------- */

  function showPreview() {
    $('preview-instructions').appendChild($('instructions-text').cloneNode(true)).removeAttribute('id');
    let urls = [];
    try { urls = JSON.parse($('example-images').textContent); } catch (e) { urls = []; }
    const box = $('preview-choices');
    urls.slice(0, 3).forEach((url, i) => {
      const fig = document.createElement('div');
      fig.className = 'choice example';
      const key = document.createElement('span');
      key.className = 'choice-key';
      key.setAttribute('aria-hidden', 'true');
      key.textContent = String(i + 1);
      const img = document.createElement('img');
      img.src = url;
      img.alt = 'Example picture ' + (i + 1) + ' of 3';
      img.width = 298;
      img.height = 298;
      fig.append(key, img);
      box.appendChild(fig);
    });
    show('preview');
  }

  $('consent-yes').addEventListener('click', () => show('instructions'));
  $('consent-no').addEventListener('click', () => show('declined'));
  $('start').addEventListener('click', () => {
    $('start').disabled = true;
    show('loading');
    startSession().finally(() => { $('start').disabled = false; });
  });

  // Back/forward cache: a page restored from it may show a stale trial.
  window.addEventListener('pageshow', (ev) => {
    if (ev.persisted && session && document.body.dataset.screen === 'trial') nextTrial();
  });

  if (who.preview) showPreview();
  else if (who.platform === 'mturk' && !who.worker_id) {
    fail('The page was opened without a worker id. Please open it from the HIT.', () => location.reload());
  } else if (session) nextTrial(); // a reload: resume where the server says we are
  else show('consent');
})();
