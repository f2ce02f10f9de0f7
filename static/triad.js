/* triad.js: the participant page's behaviour (plain JS, no framework).
 *
 * The server is the authority (paper §4; server/README.md, Participant
 * protocol): it decides which trial comes next, refuses answers sent before
 * `delay_ms`, and decides the outcome. The page shows what GET /trial says,
 * keeps the choices disabled for enable_after_ms after all three images have
 * loaded, and posts the chosen positions.
 *
 * Query parameters:
 *   MTurk:    workerId, assignmentId, hitId, turkSubmitTo
 *             (assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE is the HIT preview)
 *   Prolific: PROLIFIC_PID, STUDY_ID, SESSION_ID
 *   other:    worker_id (optional; else a random id kept in this browser)
 *   lab:      none; with study.kiosk every session is a fresh participant
 *   any:      key (the study's entry key, when the config sets access.entry_key)
 * The session id is kept in localStorage, so a reload resumes the same trial.
 *
 * The study (GET api/v1/study) gives the title, texts, wording,
 * duration, contact, breaks, questions and fallback codes, and says before
 * consent whether the study still takes participants and whether this one
 * has taken part already.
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

  let sessionKey = 'triad:session:' + who.worker_id + ':' + who.assignment_id;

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
    showTimeLeft(trial);
  }

  /* The error screen. retry: what "Try again" does; null for a final answer
   * (then title replaces "Something went wrong" and there is no button). */
  function fail(message, retry, title) {
    $('error-title').textContent = title || 'Something went wrong';
    $('error-text').textContent = message;
    $('error-retry').hidden = !retry;
    $('error-retry').onclick = retry ? () => { show('loading'); retry(); } : null;
    errorExtras(!!retry);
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
    if (e instanceof ApiError && e.status >= 500) {
      return 'Our server had a problem' + (e.code ? ' (' + e.code + ')' : '') + '. Please try again in a moment.';
    }
    if (e instanceof ApiError) return e.message + (e.code ? ' (' + e.code + ')' : '');
    return String(e && e.message ? e.message : e);
  }

  /* ---------- session ---------- */

  let session = store.getItem(sessionKey);
  let lastPhase = null;

  async function startSession() {
    const body = { worker_id: who.worker_id };
    for (const k of ['assignment_id', 'hit_id', 'turk_submit_to', 'platform']) if (who[k]) body[k] = who[k];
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
    if (breakDue(reply)) {
      showBreak(nextTrial);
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
      setSrcset(imgs, trial);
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
      : 'Select the <strong>two</strong> ' + escapeHtml(W.items) + ' that look most alike.';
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
      : right ? 'Not quite: the two marked “Most alike” are the pair.' : 'Not quite: look again at which two are most alike.';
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
    if (questionsDue(outcome) && data.questions_answered !== true) { // answered: in any browser
      showQuestions(() => showDone(data));
      return;
    }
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
        $('done-prolific-link').href = prolificReturnUrl(code);
        $('done-prolific').hidden = false;
        if (outcome === 'rejected_training') {
          $('done-text').textContent = 'Too many of the practice questions were answered wrongly, so the study ends here. ' +
            'Please return to Prolific with the code below, which marks you as screened out.';
        }
      }
      if (who.platform === 'kiosk') {
        $('done-code').hidden = true;
        $('done-kiosk').hidden = false;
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
    const urls = STUDY && Array.isArray(STUDY.preview) ? STUDY.preview : [];
    const hi = STUDY && Array.isArray(STUDY.preview_2x) ? STUDY.preview_2x : [];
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
      if (hi[i] && hi[i] !== url) img.srcset = hi[i] + ' 2x';
      img.alt = 'Example ' + W.item + ' ' + (i + 1) + ' of 3';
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


  /* ---------- the study: text, checks before consent, breaks,
   * time left, questions, error extras, srcset, kiosk ---------- */

  let STUDY = null; // GET api/v1/study
  const W = { item: 'picture', items: 'pictures' }; // the study's wording
  let breaksShown = new Set();

  function escapeHtml(s) {
    return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);
  }

  function capital(s) { return s ? s[0].toUpperCase() + s.slice(1) : s; }

  function prolificReturnUrl(code) {
    return 'https://app.prolific.com/submissions/complete?cc=' + encodeURIComponent(code);
  }

  /* The researcher's own HTML (consent.html, instructions.html) into el. It
   * comes from the study's config, like the page itself; the page's CSP runs
   * no scripts in it. */
  function setHtml(el, html) {
    if (typeof html === 'string' && html.trim()) el.innerHTML = html;
  }

  function applyStudy(st) {
    STUDY = st;
    if (st.item) W.item = String(st.item);
    if (st.items) W.items = String(st.items);
    if (st.title) {
      document.title = st.title;
      $('study-title').textContent = st.title;
    }
    setHtml($('consent-text'), st.consent_html);
    setHtml($('instructions-text'), st.instructions_html);
    const mins = Number(st.estimated_minutes) || 0;
    $('consent-duration').textContent = mins ? 'It takes about ' + mins + ' minute' + (mins === 1 ? '' : 's') + '.' : '';
    if (st.contact) $('consent-contact').textContent = 'If you have questions about the study, contact ' + st.contact + '.';
    buttons.forEach((b, i) => { b.querySelector('img').alt = capital(W.item) + ' ' + (i + 1) + ' of 3'; });
    $('choices').setAttribute('aria-label', 'Three ' + W.items);
  }

  /* Lab use: no platform ids; a participant keeps their id until "Next participant". */
  function applyKiosk() {
    let id = store.getItem('triad:kiosk-id');
    if (!id) {
      id = 'kiosk-' + randomId();
      store.setItem('triad:kiosk-id', id);
    }
    Object.assign(who, { platform: 'kiosk', preview: false, worker_id: id, assignment_id: '', hit_id: '', turk_submit_to: '' });
    document.body.classList.remove('is-mturk');
    sessionKey = 'triad:session:' + who.worker_id + ':';
  }

  $('done-next-participant').addEventListener('click', () => {
    store.removeItem(sessionKey);
    store.removeItem('triad:kiosk-id');
    location.reload();
  });

  /* "About N minutes left": the trials still to come, each delay_ms plus
   * seconds_per_trial (the same estimate as the consent's duration). */
  function showTimeLeft(trial) {
    const el = $('time-left');
    if (!STUDY || !STUDY.show_time_remaining) { el.hidden = true; return; }
    const per = (Number(STUDY.delay_ms) || 0) + 1000 * (Number(STUDY.seconds_per_trial) || 0);
    let left = Math.max(0, (Number(trial.total) || 0) - (Number(trial.index) || 0));
    if (trial.phase === 'training') left += Number(STUDY.trials && STUDY.trials.experiment) || 0;
    const mins = Math.ceil((left * per) / 60000);
    el.textContent = mins <= 1 ? 'about a minute left' : 'about ' + mins + ' min left';
    el.hidden = false;
  }

  /* A rest break after every break_every-th experiment answer (not after the last). */
  function breakDue(reply) {
    const k = STUDY ? Number(STUDY.break_every) || 0 : 0;
    const t = T.trial;
    if (!k || !t || t.phase !== 'experiment' || !reply || reply.state !== 'experiment') return false;
    const answered = (Number(t.index) || 0) + 1;
    if (answered % k !== 0 || answered >= (Number(t.total) || 0) || breaksShown.has(answered)) return false;
    breaksShown.add(answered);
    return true;
  }

  function showBreak(then) {
    $('progress').hidden = true;
    const left = (Number(T.trial.total) || 0) - (Number(T.trial.index) || 0) - 1;
    $('break-text').textContent = 'Rest your eyes for a moment. Continue when you are ready: ' + left +
      ' question' + (left === 1 ? '' : 's') + ' to go.';
    show('break');
    $('break-next').focus({ preventScroll: true });
    $('break-next').onclick = () => { $('break-next').onclick = null; then(); };
  }

  /* The questions step: once, after the last trial, for those who did the study. */
  const questionsKey = () => 'triad:questions:' + session;

  function questionsDue(outcome) {
    return !!(STUDY && Array.isArray(STUDY.questions) && STUDY.questions.length && session &&
      (outcome === 'accepted' || outcome === 'rejected_validation') && !store.getItem(questionsKey()));
  }

  function showQuestions(then) {
    const box = $('questions-fields');
    box.textContent = '';
    for (const q of STUDY.questions) {
      const wrap = document.createElement('div');
      wrap.className = 'question';
      const id = 'q-' + q.id;
      const label = document.createElement('label');
      label.htmlFor = id;
      label.textContent = q.label + (q.required ? ' (required)' : '');
      let input;
      if (q.type === 'choice') {
        input = document.createElement('select');
        input.add(new Option('Choose…', ''));
        for (const o of q.options || []) input.add(new Option(o, o));
      } else if (q.type === 'number') {
        input = document.createElement('input');
        input.type = 'number';
        input.inputMode = 'decimal';
      } else {
        input = document.createElement('textarea');
        input.rows = 3;
        input.maxLength = 2000;
      }
      input.id = id;
      input.name = q.id;
      if (q.required) input.required = true;
      wrap.append(label, input);
      box.appendChild(wrap);
    }
    $('progress').hidden = true;
    $('questions-error').hidden = true;
    box.oninput = () => { $('questions-error').hidden = true; };
    show('questions');
    $('questions-form').onsubmit = async (ev) => {
      ev.preventDefault();
      const answers = {};
      for (const q of STUDY.questions) {
        const v = $('q-' + q.id).value.trim();
        if (!v) {
          if (q.required) { questionsError('Please answer: ' + q.label); return; }
          continue;
        }
        if (q.type === 'number') {
          if (!Number.isFinite(Number(v))) { questionsError('Please give a number: ' + q.label); return; }
          answers[q.id] = Number(v);
        } else answers[q.id] = v;
      }
      $('questions-submit').disabled = true;
      try {
        await requestRetry('POST', 'sessions/' + encodeURIComponent(session) + '/questions', { answers });
        store.setItem(questionsKey(), '1');
        then();
      } catch (e) {
        questionsError('Your answers could not be sent: ' + describe(e) + ' Press Continue to try again.');
      } finally {
        $('questions-submit').disabled = false;
      }
    };
  }

  function questionsError(text) {
    $('questions-error').textContent = text;
    $('questions-error').hidden = false;
  }

  /* The error screen's contact and, for a failure on our side (technical:
   * there is a retry), the study's fallback code (Prolific: failure_code). */
  function errorExtras(technical) {
    const contact = STUDY && STUDY.contact;
    $('error-contact').hidden = !contact;
    if (contact) $('error-contact').textContent = 'If you need help, contact ' + contact + '.';
    const code = STUDY ? (who.platform === 'prolific' ? STUDY.prolific_failure_code : STUDY.fallback_code) : '';
    const showCode = technical && !!code && who.platform !== 'mturk' && who.platform !== 'kiosk';
    $('error-code').hidden = !showCode;
    $('error-code-value').textContent = showCode ? code : '';
    $('error-prolific').hidden = !(showCode && who.platform === 'prolific');
    if (showCode && who.platform === 'prolific') $('error-prolific-link').href = prolificReturnUrl(code);
  }

  /* High-density screens: the 2x images, where the study has them. */
  function setSrcset(imgs, trial) {
    const hi = Array.isArray(trial.images_2x) ? trial.images_2x : [];
    imgs.forEach((img, i) => {
      if (hi[i] && hi[i] !== trial.images[i]) img.srcset = hi[i] + ' 2x';
      else img.removeAttribute('srcset');
    });
  }

  /* Start-up: the study first, so that a finished study and a repeat worker
   * hear it before reading the consent. */
  async function boot() {
    const q = new URLSearchParams();
    if (who.worker_id) q.set('worker_id', who.worker_id);
    if (who.assignment_id && !who.preview) q.set('assignment_id', who.assignment_id);
    let st;
    try {
      st = await requestRetry('GET', 'study' + (q.toString() ? '?' + q : ''));
    } catch (e) {
      fail(describe(e), boot);
      return;
    }
    applyStudy(st);
    if (st.kiosk) applyKiosk(); // lab use: whatever ids the URL carries
    else if (who.preview) { showPreview(); return; }
    if (who.platform === 'mturk' && !who.worker_id) {
      fail('The page was opened without a worker id. Please open it from the HIT.', () => location.reload());
      return;
    }
    session = store.getItem(sessionKey);
    if (session) { nextTrial(); return; } // a reload: resume where the server says we are
    if (st.resumes) { // the same link in another browser: consent was given, maybe all of it done
      show('loading');
      startSession();
      return;
    }
    if (!st.accepting) {
      fail('This study has collected all the answers it needs and takes no more participants. ' +
        'Thank you for your interest!', null, 'The study is complete');
      return;
    }
    if (st.taken_part && who.platform !== 'kiosk') {
      fail('Our records show that you have already taken part in this study, which can be done only once. ' +
        'Thank you for your interest!', null, 'Already taken part');
      return;
    }
    show('consent');
  }

  boot();
})();
