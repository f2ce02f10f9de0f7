/* match_admin.js: the dashboard's matching-study panel (paper §7.2), separate
 * from admin.js. It uses the token admin.js keeps in sessionStorage, reads
 * GET /api/v1/admin/match/analysis and shows, per task and condition, the
 * means of time to completion, the errors, the ratings and the grid share
 * (Figs. 9, 10, 12, 13), the paired tests between the conditions (Table 1),
 * one participant's error over time (Fig. 11), and the participants with
 * their progress. On a triplet study the
 * endpoint answers 404 and the panel stays hidden. */
'use strict';

(function () {
  var API = 'api/v1/admin/';
  var TOKEN_KEY = 'triad.admin.token';
  var card = document.getElementById('match-card');
  if (!card) return;
  var $ = function (id) { return document.getElementById(id); };
  var COND = { 1: 'grid + sliders', 3: 'sliders only' };
  var COLOR = { 1: '#0b57d0', 3: '#d66a00' };
  var METRICS = [
    ['time_s', 'time (s)'], ['space_dist', 'space distance'], ['param_mse', 'parameter MSE'],
    ['image_mse', 'image MSE'], ['cuberoot', 'cube-root error'], ['rating', 'rating'], ['grid_share', 'grid share']];
  var last = null, timer = null;

  function token() { try { return sessionStorage.getItem(TOKEN_KEY); } catch (e) { return null; } }

  function fmt(v, digits) {
    if (v === null || v === undefined || !isFinite(v)) return '–';
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e4)) return v.toExponential(2);
    return v.toFixed(digits === undefined ? 3 : digits);
  }
  function pfmt(p) { return p === null || p === undefined ? '–' : p < 0.001 ? '<0.001' : p.toFixed(3); }

  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }

  function taskName(a, t) { return t === null ? 'all tasks' : (a.tasks[t] ? a.tasks[t].id : 'task ' + t); }

  function summaryTable(a) {
    var tb = $('match-summary').querySelector('tbody');
    tb.textContent = '';
    var tasks = [null].concat(a.tasks.map(function (t) { return t.task_idx; }));
    tasks.forEach(function (t) {
      a.conditions.forEach(function (c) {
        var tr = el('tr');
        tr.append(el('td', taskName(a, t)), el('td', COND[c.condition] || String(c.condition)));
        var n = 0;
        METRICS.forEach(function (m) {
          var s = a.summary.find(function (x) { return x.task === t && x.condition === c.condition && x.metric === m[0]; });
          if (s && s.n > n) n = s.n;
          tr.append(el('td', s && s.n ? fmt(s.mean, m[0] === 'rating' ? 2 : 3) + (s.se !== null ? ' ± ' + fmt(s.se, m[0] === 'rating' ? 2 : 3) : '') : '–', 'num'));
        });
        tr.insertBefore(el('td', String(n), 'num'), tr.children[2]);
        tb.append(tr);
      });
    });
  }

  function testsTable(a) {
    var tb = $('match-tests').querySelector('tbody');
    tb.textContent = '';
    a.tests.concat(a.grid_use).forEach(function (t) {
      var tr = el('tr');
      var name = t.metric === 'grid_vs_slider_ops' ? 'grid vs slider ops (1)' : t.metric;
      [taskName(a, t.task), name, String(t.n), fmt(t.mean_a), fmt(t.mean_b), pfmt(t.p_t),
        pfmt(t.p_w) + (t.p_w === null ? '' : t.exact ? ' (exact)' : ' (normal)')].forEach(function (v, i) {
        tr.append(el('td', v, i >= 2 ? 'num' : ''));
      });
      if ((t.p_w !== null && t.p_w < 0.05) || (t.p_t !== null && t.p_t < 0.05)) tr.className = 'signif';
      tb.append(tr);
    });
  }

  /* Fig. 11: one small SVG chart per task, a line per condition. */
  function curves(a) {
    var sel = $('match-participant'), box = $('match-curves');
    var parts = Array.from(new Set((a.curves || []).map(function (c) { return c.participant; }))).sort(function (x, y) { return x - y; });
    var keep = sel.value;
    sel.textContent = '';
    parts.forEach(function (p) { var o = el('option', 'participant ' + p); o.value = String(p); sel.append(o); });
    if (keep && parts.indexOf(Number(keep)) >= 0) sel.value = keep;
    box.textContent = '';
    if (!parts.length) { box.append(el('p', 'No finished trials yet.', 'muted small')); return; }
    var p = Number(sel.value);
    var NS = 'http://www.w3.org/2000/svg', W = 280, H = 150, L = 40, B = 22;
    a.tasks.forEach(function (task) {
      var cs = a.curves.filter(function (c) { return c.participant === p && c.task === task.task_idx; });
      var tmax = 1e-9, ymax = 1e-9;
      cs.forEach(function (c) { c.t_s.forEach(function (t, i) { tmax = Math.max(tmax, t); ymax = Math.max(ymax, c.space_dist[i] || 0); }); });
      var svg = document.createElementNS(NS, 'svg');
      svg.setAttribute('viewBox', '0 0 ' + W + ' ' + H);
      svg.setAttribute('class', 'match-curve');
      svg.setAttribute('role', 'img');
      svg.setAttribute('aria-label', 'distance to the target over time, ' + task.id);
      var axis = document.createElementNS(NS, 'path');
      axis.setAttribute('d', 'M' + L + ' 8 V' + (H - B) + ' H' + (W - 6));
      axis.setAttribute('stroke', '#9aa3ae');
      axis.setAttribute('fill', 'none');
      svg.append(axis);
      var label = function (x, y, text, anchor) {
        var t = document.createElementNS(NS, 'text');
        t.setAttribute('x', x); t.setAttribute('y', y); t.setAttribute('font-size', '10');
        t.setAttribute('text-anchor', anchor || 'start'); t.setAttribute('fill', '#4a5563');
        t.textContent = text;
        svg.append(t);
      };
      label(L - 4, 14, fmt(ymax, 2), 'end');
      label(L - 4, H - B, '0', 'end');
      label(W - 6, H - 6, fmt(tmax, 1) + ' s', 'end');
      label(L + 4, H - 6, task.id);
      cs.forEach(function (c) {
        var d = c.t_s.map(function (t, i) {
          var x = L + (W - 6 - L) * t / tmax, y = (H - B) - (H - B - 8) * (c.space_dist[i] || 0) / ymax;
          return (i ? 'L' : 'M') + x.toFixed(1) + ' ' + y.toFixed(1);
        }).join(' ');
        var path = document.createElementNS(NS, 'path');
        path.setAttribute('d', d);
        path.setAttribute('stroke', COLOR[c.condition] || '#333');
        path.setAttribute('stroke-width', '1.6');
        path.setAttribute('fill', 'none');
        svg.append(path);
      });
      box.append(svg);
    });
  }

  /* What a session's outcome means here: accepted = finished, a live state = in progress. */
  function stateName(o) {
    return o === 'accepted' ? 'finished' : o === 'training' || o === 'experiment' ? 'in progress' : o || '–';
  }

  function participantsTable(a) {
    var tb = $('match-parts').querySelector('tbody');
    tb.textContent = '';
    var by = new Map();
    a.trials.forEach(function (t) {
      var p = by.get(t.participant);
      if (!p) by.set(t.participant, p = { worker: t.worker_id, outcome: t.outcome, n: 0, done: 0, rated: 0, time: 0 });
      p.n++;
      if (t.final !== null) { p.done++; p.time += t.time_s || 0; }
      if (t.rating !== null && t.rating !== undefined) p.rated++;
    });
    Array.from(by.keys()).sort(function (x, y) { return y - x; }).forEach(function (k) {
      var p = by.get(k), tr = el('tr');
      [String(k), p.worker, stateName(p.outcome), p.done + ' / ' + p.n, p.rated + ' / ' + p.n, fmt(p.time, 1)].forEach(function (v, i) {
        tr.append(el('td', v, i >= 3 ? 'num' : ''));
      });
      tb.append(tr);
    });
    return by;
  }

  function render(a) {
    last = a;
    card.hidden = false;
    var parts = participantsTable(a), n = parts.size, finished = 0;
    parts.forEach(function (p) { if (p.outcome === 'accepted') finished++; });
    var done = a.trials.filter(function (t) { return t.final !== null; }).length;
    $('match-meta').textContent = n + ' participant' + (n === 1 ? '' : 's') + ' (' + finished + ' finished), ' + done + ' of ' + a.trials.length +
      ' task trials finished, ' + a.dims + ' dimensions. Errors: final point vs target. p: paired t-test / Wilcoxon signed-rank, conditions ' +
      a.conditions.map(function (c) { return c.condition; }).join(' vs ') + ' (analysis/README.md).';
    summaryTable(a);
    testsTable(a);
    curves(a);
  }

  function load() {
    var t = token();
    if (!t) return;
    fetch(API + 'match/analysis?curves=space', { headers: { Authorization: 'Bearer ' + t }, cache: 'no-store' })
      .then(function (r) {
        if (r.status === 404) { card.hidden = true; clearInterval(timer); timer = null; return null; }
        return r.ok ? r.json() : null;
      })
      .then(function (a) { if (a) render(a); })
      .catch(function () { /* the next refresh tries again */ });
  }

  $('match-participant').addEventListener('change', function () { if (last) curves(last); });
  Array.prototype.forEach.call(card.querySelectorAll('[data-mdl]'), function (b) {
    b.addEventListener('click', function () {
      var t = token();
      if (!t) return;
      $('match-dl-status').textContent = 'Downloading ' + b.dataset.file + '…';
      fetch(API + b.dataset.mdl, { headers: { Authorization: 'Bearer ' + t }, cache: 'no-store' })
        .then(function (r) { if (!r.ok) throw new Error('HTTP ' + r.status); return r.blob(); })
        .then(function (blob) {
          var a = document.createElement('a');
          a.href = URL.createObjectURL(blob);
          a.download = b.dataset.file;
          document.body.append(a);
          a.click();
          a.remove();
          setTimeout(function () { URL.revokeObjectURL(a.href); }, 1000);
          $('match-dl-status').textContent = '';
        })
        .catch(function (e) { $('match-dl-status').textContent = b.dataset.file + ': ' + e.message; });
    });
  });
  load();
  timer = setInterval(load, 30000); // each load runs the whole analysis on the server
  window.addEventListener('storage', load);
  document.addEventListener('visibilitychange', function () { if (!document.hidden) load(); });
  // admin.js stores the token when the researcher signs in: look again soon after.
  document.addEventListener('submit', function () { setTimeout(load, 500); }, true);
})();
