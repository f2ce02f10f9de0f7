/* admin.js: the triad dashboard.
 *
 * Reads the admin JSON endpoints with the Bearer token the researcher typed
 * (kept in sessionStorage, sent only in the Authorization header), and draws:
 * summary cards, progress per batch, mean IG per batch (log scale), training
 * and cross-validation error, the embedding scatter with stimulus thumbnails,
 * the participant funnel, the lambda cross-validation curve and a participant
 * table; download buttons fetch the exports with the token and save them.
 * Endpoint shapes are documented in README "## Monitoring and exports".
 * Metrics that a server does not report (yet) are shown as empty, never made
 * up. Charts: uPlot (static/vendor/uplot); the scatter is plain canvas because
 * its markers are images. */
(function () {
  'use strict';

  var TOKEN_KEY = 'triad.admin.token';
  var API = new URL('api/v1/', document.baseURI).pathname; // works behind a path prefix
  var $ = function (id) { return document.getElementById(id); };

  var state = {
    token: null,
    timer: null,
    charts: {},          // name -> {plot, key}
    embedding: null,     // last /embedding reply
    stimuli: {},         // id -> image URL (from status or embedding)
    images: {},          // image URL -> HTMLImageElement
    refreshing: false,
  };

  /* ---------- auth ---------- */

  function showLogin(message) {
    stopTimer();
    state.token = null;
    sessionStorage.removeItem(TOKEN_KEY);
    $('dashboard').hidden = true;
    $('top-controls').hidden = true;
    $('login').hidden = false;
    $('login-error').textContent = message || '';
    $('token').value = '';
    $('token').focus();
  }

  function showDashboard() {
    $('login').hidden = true;
    $('dashboard').hidden = false;
    $('top-controls').hidden = false;
  }

  function AuthError(msg) { this.message = msg; }

  /* GET an admin endpoint. Resolves to the parsed JSON, or null when the
   * server has no such endpoint (404: a server without that part). */
  function api(path) {
    return fetch(API + 'admin/' + path, {
      headers: { 'Authorization': 'Bearer ' + state.token, 'Accept': 'application/json' },
      cache: 'no-store',
    }).then(function (r) {
      if (r.status === 401 || r.status === 403)
        return errorText(r).then(function (t) { throw new AuthError(t || 'The token was refused.'); });
      if (r.status === 404) return null;
      if (!r.ok) return errorText(r).then(function (t) { throw new Error(path + ': ' + (t || r.status)); });
      return r.json();
    });
  }

  function errorText(r) {
    return r.text().then(function (t) {
      try { var j = JSON.parse(t); return j.error && j.error.message ? j.error.message : t; }
      catch (e) { return t; }
    }, function () { return ''; });
  }

  /* ---------- formatting ---------- */

  function num(v) { return typeof v === 'number' && isFinite(v); }
  function fmtInt(v) { return num(v) ? Math.round(v).toLocaleString('en-US') : '–'; }
  function fmtPct(v) { return num(v) ? (100 * v).toFixed(v < 0.1 ? 1 : 0) + '%' : '–'; }
  function fmtExp(v) { return num(v) ? (v !== 0 && (Math.abs(v) < 1e-3 || Math.abs(v) >= 1e4) ? v.toExponential(2) : v.toPrecision(3)) : '–'; }
  function fmtDuration(s) {
    if (!num(s) || s < 0) return '–';
    if (s < 60) return Math.round(s) + ' s';
    if (s < 3600) return Math.round(s / 60) + ' min';
    if (s < 86400) return Math.floor(s / 3600) + ' h ' + Math.round((s % 3600) / 60) + ' min';
    return Math.floor(s / 86400) + ' d ' + Math.round((s % 86400) / 3600) + ' h';
  }
  function fmtTime(iso) {
    if (!iso) return '–';
    var d = new Date(iso);
    return isNaN(d) ? String(iso) : d.toISOString().replace('T', ' ').slice(0, 16) + 'Z';
  }
  function pick(o, names) {
    for (var i = 0; o && i < names.length; i++) {
      var v = names[i].split('.').reduce(function (a, k) { return a == null ? a : a[k]; }, o);
      if (v !== undefined && v !== null) return v;
    }
    return null;
  }
  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    for (var k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text != null) e.textContent = text;
    return e;
  }
  function empty(id, message) {
    var box = $(id);
    box.hidden = !message;
    box.textContent = message || '';
  }

  /* ---------- normalising replies (documented shapes, a few aliases) ---------- */

  function batchList(reply) {
    var list = Array.isArray(reply) ? reply : reply && (reply.batches || reply.items);
    return (list || []).map(function (b) {
      return {
        index: pick(b, ['index', 'batch', 'id']),
        state: pick(b, ['state', 'status']) || '',
        selector: pick(b, ['selector']) || '',
        fallback: pick(b, ['fallback']) || null,
        schedule: pick(b, ['metrics.schedule']) || null, // how the scheduler chose it (early start)
        triplets: pick(b, ['n_triplets', 'triplet_count', 'triplets']),
        // responses_counted: accepted responses that count toward completion
        // (at most responses_per_triplet per triplet).
        accepted: pick(b, ['responses_counted', 'responses.counted', 'responses.accepted', 'responses_accepted']),
        needed: pick(b, ['responses_needed', 'responses.needed']),
        // every accepted response, those beyond the quota included
        total: pick(b, ['responses_accepted']),
        meanIg: pick(b, ['mean_ig', 'mean_info_gain', 'metrics.mean_ig', 'metrics.mean_info_gain']),
        trainErr: pick(b, ['training_error', 'train_error', 'metrics.training_error']),
        cvErr: pick(b, ['cv_error', 'metrics.cv_error']),
      };
    }).filter(function (b) { return b.index != null; })
      .sort(function (a, b) { return a.index - b.index; });
  }

  /* The convergence series: /convergence when the server has it, else the
   * same per-batch numbers as /batches carries them. */
  function convergenceSeries(conv, batches) {
    var rows = conv && (conv.series || conv.batches);
    if (Array.isArray(rows))
      return rows.map(function (r) {
        return {
          batch: pick(r, ['batch', 'index']),
          meanIg: pick(r, ['mean_ig', 'mean_info_gain']),
          trainErr: pick(r, ['training_error', 'train_error']),
          cvErr: pick(r, ['cv_error', 'validation_error']),
          fit: pick(r, ['fit']),
          lambda: pick(r, ['lambda']),
          dims: pick(r, ['dims']),
          fitted: pick(r, ['responses_fitted']),
        };
      }).filter(function (r) { return r.batch != null; });
    return batches.map(function (b) {
      return { batch: b.index, meanIg: b.meanIg, trainErr: b.trainErr, cvErr: b.cvErr };
    });
  }

  /* lambda CV: {lambda:[..], train_mean:[..], train_sd, val_mean, val_sd, best_lambda}
   * or {points:[{lambda, train_mean, ...}], best_lambda}. */
  function lambdaCurve(conv, emb) {
    var c = pick(conv, ['lambda_cv']) || pick(emb, ['lambda_cv', 'final.lambda_cv']);
    if (!c) return null;
    var pts = Array.isArray(c) ? c : c.points || c.curve;
    var out = { best: pick(c, ['best_lambda', 'best']), lambda: [], tm: [], ts: [], vm: [], vs: [],
      rule: pick(c, ['rule']), edge: pick(c, ['at_grid_edge']),
      uncertified: (pick(c, ['uncertified']) || []).reduce(function (a, v) { return a + (num(v) ? v : 0); }, 0),
      repeats: pick(c, ['repeats']), configured: pick(c, ['lambda_configured']), responses: pick(c, ['responses']) };
    if (Array.isArray(pts)) {
      pts.forEach(function (p) {
        out.lambda.push(p.lambda);
        out.tm.push(pick(p, ['train_mean', 'training_error', 'train']));
        out.ts.push(pick(p, ['train_sd']));
        out.vm.push(pick(p, ['val_mean', 'validation_error', 'cv_error', 'val']));
        out.vs.push(pick(p, ['val_sd']));
      });
    } else if (Array.isArray(c.lambda)) {
      out.lambda = c.lambda;
      out.tm = c.training_error_mean || c.train_mean || []; out.ts = c.training_error_sd || c.train_sd || [];
      out.vm = c.validation_error_mean || c.val_mean || []; out.vs = c.validation_error_sd || c.val_sd || [];
    }
    return out.lambda.length ? out : null;
  }

  /* One embedding: {batch, dimensions, eigenvalues, variance_explained,
   * points:[{id, image, x:[..]}]} or coordinates by id {id: [..]}. */
  function embeddingPoints(e) {
    if (!e) return null;
    var pts = [];
    if (Array.isArray(e.points || e.stimuli)) {
      (e.points || e.stimuli).forEach(function (p) {
        var x = pick(p, ['x', 'coords', 'coordinates']);
        if (Array.isArray(x)) pts.push({ id: String(p.id), image: p.image || state.stimuli[p.id], x: x });
      });
    } else if (e.coordinates && typeof e.coordinates === 'object') {
      Object.keys(e.coordinates).forEach(function (id) {
        pts.push({ id: id, image: (e.images && e.images[id]) || state.stimuli[id], x: e.coordinates[id] });
      });
    }
    if (!pts.length) return null;
    var dims = Math.min.apply(null, pts.map(function (p) { return p.x.length; }));
    return {
      points: pts, dims: dims,
      batch: pick(e, ['batch', 'batch_index']),
      kind: pick(e, ['kind']),
      responses: pick(e, ['responses']),
      eig: e.eigenvalues || [],
      varExp: e.variance_explained || [],
      lambda: pick(e, ['lambda']),
    };
  }

  /* ---------- rendering ---------- */

  function renderStatus(s) {
    if (!s) {
      ['stat-batch', 'stat-responses', 'stat-participants', 'stat-eta'].forEach(function (id) { $(id).textContent = '–'; });
      $('state-badge').textContent = 'no status';
      return;
    }
    var name = pick(s, ['experiment.name', 'name']);
    $('exp-name').textContent = name ? '· ' + name : '';
    document.title = 'triad · ' + (name || 'dashboard');
    var st = pick(s, ['experiment.state', 'state']) || '?';
    var badge = $('state-badge');
    badge.textContent = String(st).replace(/_/g, ' ');
    badge.className = 'badge state-' + String(st).replace(/[^a-z_]/gi, '');

    var bi = pick(s, ['batch.current', 'batch.index']);
    var bm = pick(s, ['batch.max_iterations', 'batch.max']);
    $('stat-batch').textContent = (bi != null ? bi : '–') + (bm != null ? ' of ' + bm : '');
    $('stat-batch-sub').textContent = pick(s, ['batch.state']) ? 'current batch ' + pick(s, ['batch.state']) : '';

    var got = pick(s, ['progress.responses_collected', 'responses_accepted']);
    var need = pick(s, ['progress.responses_needed']);
    $('stat-responses').textContent = fmtInt(got) + (num(need) ? ' / ' + fmtInt(need) : '');
    var frac = num(got) && num(need) && need > 0 ? Math.min(1, got / need) : 0;
    $('stat-responses-bar').style.width = (100 * frac).toFixed(1) + '%';
    var bgot = pick(s, ['batch.responses_counted']), bneed = pick(s, ['batch.responses_needed']);
    // Sessions under way when a batch completes finish on it, so more are
    // accepted than the quotas count: say how many.
    var all = pick(s, ['responses_accepted']);
    $('stat-responses-sub').textContent = (num(bgot) && num(bneed)
      ? 'this batch ' + fmtInt(bgot) + ' / ' + fmtInt(bneed) + '; ' : '') +
      'total at ' + (bm != null ? bm : 'max') + ' batches' +
      (num(all) && num(got) && all > got ? '; ' + fmtInt(all) + ' accepted in all' : '');

    var p = inProgress(pick(s, ['participants']) || {});
    $('stat-participants').textContent = fmtInt(pick(p, ['started', 'total']));
    $('stat-participants-sub').textContent = fmtInt(p.accepted) + ' accepted · ' +
      fmtInt(pick(p, ['in_progress', 'active'])) + ' in progress';

    var eta = pick(s, ['progress.eta_s']);
    var rate = pick(s, ['progress.responses_per_hour']);
    $('stat-eta').textContent = st === 'converged' || st === 'finished' ? 'done' : num(eta) ? fmtDuration(eta) : '–';
    $('stat-eta-sub').textContent = num(rate) ? fmtInt(rate) + ' accepted responses / h recently'
      : 'no recent responses to estimate from';

    state.selector = pick(s, ['sampling.selector']);
    var thr = pick(s, ['sampling.min_mean_info_gain', 'min_mean_info_gain']);
    if (num(thr)) $('ig-threshold').textContent = thr > 0 ? fmtExp(thr) + ' bits' : '0 bits, i.e. only at max_iterations';
    var stim = pick(s, ['stimuli']);
    if (Array.isArray(stim))
      stim.forEach(function (x) { if (x && x.id && x.image) state.stimuli[x.id] = x.image; });
  }

  function renderBatches(batches) {
    var table = $('batches-table'), body = table.tBodies[0];
    body.textContent = '';
    if (!batches.length) {
      table.hidden = true;
      empty('batches-empty', 'No batches reported yet.');
      return;
    }
    table.hidden = false;
    empty('batches-empty', '');
    batches.forEach(function (b) {
      var tr = el('tr');
      tr.appendChild(el('td', null, String(b.index)));
      tr.appendChild(el('td', null, String(b.state).replace(/_/g, ' ')));
      tr.appendChild(selectorCell(b));
      tr.appendChild(el('td', { 'class': 'num' }, fmtInt(b.triplets)));
      var td = el('td', { 'class': 'wide' });
      var frac = num(b.accepted) && num(b.needed) && b.needed > 0 ? Math.min(1, b.accepted / b.needed) : 0;
      var bar = el('div', { 'class': 'bar', role: 'progressbar', 'aria-valuemin': '0', 'aria-valuemax': '100',
        'aria-valuenow': String(Math.round(100 * frac)) });
      var fill = el('div', { 'class': 'fill' + (frac >= 1 ? ' done' : '') });
      fill.style.width = (100 * frac).toFixed(1) + '%';
      bar.appendChild(fill);
      td.appendChild(bar);
      td.appendChild(el('span', { 'class': 'small muted' }, fmtInt(b.accepted) + ' / ' + fmtInt(b.needed) +
        (num(b.total) && num(b.accepted) && b.total > b.accepted ? ' · ' + fmtInt(b.total) + ' accepted in all' : '')));
      tr.appendChild(td);
      tr.appendChild(el('td', { 'class': 'num' }, fmtExp(b.meanIg)));
      body.appendChild(tr);
    });
  }

  /* (Re)draws a uPlot chart only when its data changed. */
  function plot(name, box, opts, data, key) {
    var c = state.charts[name];
    if (c && c.key === key) return;
    if (c) c.plot.destroy();
    opts.width = Math.max(240, box.clientWidth - 4);
    opts.height = opts.height || 260;
    box.textContent = '';
    state.charts[name] = { plot: new uPlot(opts, data, box), key: key };
  }

  function dropChart(name, box) {
    if (state.charts[name]) { state.charts[name].plot.destroy(); delete state.charts[name]; }
    box.textContent = '';
  }

  var axisStyle = { stroke: '#4a5563', grid: { stroke: '#e6e9ee', width: 1 }, ticks: { stroke: '#cfd5dd', width: 1 } };
  function axes(xLabel, yLabel, yValues, xWhole) {
    var x = Object.assign({ label: xLabel }, axisStyle);
    if (xWhole) { // batches and λ are whole numbers: no 1.5 ticks
      x.incrs = [1, 2, 5, 10, 20, 50, 100];
      x.values = function (u, vals) { return vals.map(function (v) { return String(Math.round(v)); }); };
    }
    var y = Object.assign({ label: yLabel, size: 64 }, axisStyle);
    if (yValues) y.values = yValues;
    return [x, y];
  }

  function renderConvergence(series) {
    var xs = series.map(function (r) { return r.batch; });
    // Mean IG: log scale needs positive values; a missing or zero IG is a gap.
    var ig = series.map(function (r) { return num(r.meanIg) && r.meanIg > 0 ? r.meanIg : null; });
    var box = $('chart-ig');
    if (!ig.some(function (v) { return v != null; })) {
      dropChart('ig', box);
      empty('chart-ig-empty', !series.length ? 'No batches yet.' : state.selector === 'random'
        ? 'No information gain: the random selector draws every batch at random (its refits after each batch are in the panels below).'
        : 'No information-gain figures yet: batch 1 is random, and later batches report their mean IG once the adaptive selector has scored them.');
    } else {
      empty('chart-ig-empty', '');
      plot('ig', box, {
        scales: { x: { time: false }, y: { distr: 3, log: 10 } },
        axes: axes('batch', 'mean IG (bits)', function (u, vals) {
          return vals.map(function (v) { return v > 0 ? v.toExponential(0) : ''; });
        }, true),
        series: [{ label: 'batch' }, { label: 'mean IG', stroke: '#2563eb', width: 2, points: { show: true, size: 7 }, spanGaps: true, value: function (u, v) { return fmtExp(v); } }],
      }, [xs, ig], JSON.stringify([xs, ig]));
    }
    var tr = series.map(function (r) { return num(r.trainErr) ? r.trainErr : null; });
    var cv = series.map(function (r) { return num(r.cvErr) ? r.cvErr : null; });
    var ebox = $('chart-err');
    if (!tr.concat(cv).some(function (v) { return v != null; })) {
      dropChart('err', ebox);
      $('err-meta').textContent = '';
      empty('chart-err-empty', !series.length ? 'No batches yet.'
        : 'No error figures yet: the first comes with the refit when batch 1 completes.');
    } else {
      empty('chart-err-empty', '');
      $('err-meta').textContent = errMeta(series);
      plot('err', ebox, {
        scales: { x: { time: false }, y: { range: function (u, lo, hi) { return [0, Math.min(1, Math.max(0.05, hi * 1.15))]; } } },
        axes: axes('after batch', 'error', function (u, vals) { return vals.map(function (v) { return fmtPct(v); }); }, true),
        series: [{ label: 'batch' },
          { label: 'training', stroke: '#2563eb', width: 2, points: { show: true, size: 6 }, spanGaps: true, value: function (u, v) { return fmtPct(v); } },
          { label: 'cross-validation', stroke: '#dc2626', width: 2, dash: [6, 4], points: { show: true, size: 6 }, spanGaps: true, value: function (u, v) { return fmtPct(v); } }],
      }, [xs, tr, cv], JSON.stringify([xs, tr, cv]));
    }
  }

  /* Which fits the error points are: each batch refit's λ (it follows the
   * number of responses) and fitted dimension, and the final fit with its
   * (maybe cross-validated) λ. */
  function errMeta(series) {
    var refits = [], fin = null;
    series.forEach(function (r) {
      if (r.fit === 'final') fin = r;
      else if (num(r.lambda)) refits.push('batch ' + r.batch + ': λ ' + fmtLambda(r.lambda) + (num(r.dims) ? ', ' + r.dims + '-D' : ''));
    });
    var t = refits.length ? 'Refits after each batch (' + refits.join('; ') + ')' : '';
    if (fin) {
      t += (t ? '; ' : '') + 'final fit after batch ' + fin.batch + (num(fin.lambda) ? ' at λ = ' + fmtLambda(fin.lambda) : '') +
        (num(fin.dims) ? ', ' + fin.dims + '-D' : '') +
        (num(fin.fitted) ? ' on ' + fmtInt(fin.fitted) + ' responses' : '') +
        (num(fin.cvErr) ? ', held-out error ' + fmtPct(fin.cvErr) + ' (λ cross-validation)' : '');
    }
    return t ? t + '.' : '';
  }
  function fmtLambda(v) { return v >= 10 ? v.toFixed(0) : v.toPrecision(2); }

  /* The collection curve: accepted test responses so far, at each accepted
   * participant's finish (convergence.timeline = [[t_s, n], ...]). */
  function renderTimeline(conv) {
    var box = $('chart-time');
    var tl = conv && Array.isArray(conv.timeline) ? conv.timeline : [];
    if (!tl.length) {
      dropChart('time', box);
      empty('chart-time-empty', conv ? 'No participant has been accepted yet.' : 'This server does not report the collection timeline.');
      return;
    }
    empty('chart-time-empty', '');
    var xs = tl.map(function (p) { return p[0]; }), ys = tl.map(function (p) { return p[1]; });
    if (xs.length === 1) { xs = [xs[0] - 60, xs[0]]; ys = [0, ys[0]]; } // one point: show the step from zero
    var ax = axes('time (local)', 'responses', function (u, vals) { return vals.map(fmtInt); });
    ax[1].incrs = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000];
    plot('time', box, {
      scales: { x: { time: true }, y: { range: function (u, lo, hi) { return [0, Math.max(10, hi * 1.1)]; } } },
      axes: ax,
      series: [{ label: 'time' }, { label: 'accepted responses', stroke: '#16a34a', width: 2,
        fill: 'rgba(22,163,74,0.10)', points: { show: xs.length < 60, size: 5 }, value: function (u, v) { return fmtInt(v); } }],
    }, [xs, ys], JSON.stringify([xs, ys]));
  }

  function renderLambda(curve) {
    var box = $('chart-lambda');
    if (!curve) {
      dropChart('lambda', box);
      $('lambda-meta').textContent = '';
      empty('chart-lambda-empty', 'No λ cross-validation has been run for this experiment (it runs on the final data when the config asks for it, or with `triad cv` on an export).');
      return;
    }
    empty('chart-lambda-empty', '');
    function band(m, s, sign) { return m.map(function (v, i) { return num(v) && num(s[i]) ? v + sign * s[i] : null; }); }
    var data = [curve.lambda, curve.tm, curve.vm, band(curve.tm, curve.ts, 1), band(curve.tm, curve.ts, -1),
      band(curve.vm, curve.vs, 1), band(curve.vm, curve.vs, -1)];
    var best = curve.best;
    $('lambda-meta').textContent = 'mean ± sd over ' + (num(curve.repeats) ? curve.repeats + ' random 4:1 splits' : 'the folds') +
      (num(curve.responses) ? ' of ' + fmtInt(curve.responses) + ' responses' : '') +
      (num(best) ? '; chosen λ = ' + best + ' (dashed' + (curve.rule === 'one_se' ? ', one-standard-error rule' : curve.rule === 'min' ? ', lowest error' : '') + ')' : '') +
      (curve.edge === 'low' || curve.edge === 'high' ? ' at the ' + curve.edge + ' end of the grid' : '') +
      (curve.uncertified ? '; ' + curve.uncertified + ' solves not certified' : '') +
      (num(curve.configured) ? ', λ without cross-validation = ' + fmtLambda(curve.configured) : '');
    var faint = function (c) { return { stroke: c, width: 0.5, points: { show: false }, label: '±sd', value: function (u, v) { return fmtPct(v); } }; };
    plot('lambda', box, {
      height: 280,
      // errors are fractions: the ± sd band may pass 100%, the axis does not
      scales: { x: { time: false }, y: { range: function (u, lo, hi) { return [0, Math.min(1, Math.max(0.05, hi * 1.1))]; } } },
      axes: axes('λ', 'error', function (u, vals) { return vals.map(fmtPct); }, true),
      series: [{ label: 'λ' },
        { label: 'training', stroke: '#2563eb', width: 2, value: function (u, v) { return fmtPct(v); } },
        { label: 'validation', stroke: '#dc2626', width: 2, value: function (u, v) { return fmtPct(v); } },
        faint('#93b4f5'), faint('#93b4f5'), faint('#f0a3a3'), faint('#f0a3a3')],
      bands: [{ series: [3, 4], fill: 'rgba(37,99,235,0.12)' }, { series: [5, 6], fill: 'rgba(220,38,38,0.12)' }],
      legend: { show: true },
      hooks: { draw: [function (u) {
        if (!num(best)) return;
        var x = Math.round(u.valToPos(best, 'x', true));
        var ctx = u.ctx;
        ctx.save();
        ctx.strokeStyle = '#111827'; ctx.setLineDash([4, 4]); ctx.lineWidth = 1;
        ctx.beginPath(); ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height); ctx.stroke();
        ctx.restore();
      }] },
    }, data, JSON.stringify(data) + best);
  }

  /* ----- embedding scatter ----- */

  function fillAxisSelect(sel, dims, want) {
    var cur = sel.value !== '' ? +sel.value : want;
    if (sel.options.length !== dims) {
      sel.textContent = '';
      for (var d = 0; d < dims; d++) sel.appendChild(el('option', { value: String(d) }, 'dimension ' + (d + 1)));
    }
    sel.value = String(Math.min(cur, dims - 1));
  }

  function currentEmbedding() {
    var r = state.embedding;
    if (!r) return null;
    var which = $('emb-which').value;
    var e = which === 'final' ? r.final : (r.current || (r.points || r.coordinates ? r : null));
    return embeddingPoints(e);
  }

  function image(url) {
    if (!url) return null;
    var img = state.images[url];
    if (!img) {
      img = state.images[url] = new Image();
      img.onload = drawScatter;
      img.src = url;
    }
    return img.complete && img.naturalWidth ? img : null;
  }

  function drawScatter() {
    var canvas = $('emb-canvas');
    var emb = currentEmbedding();
    var wrap = canvas.parentNode;
    if (!emb || emb.dims < 1) {
      wrap.hidden = true;
      // Keep "which" usable (current/final), hide the axis controls.
      ['emb-x', 'emb-y', 'emb-size'].forEach(function (id) { $(id).parentNode.hidden = true; });
      $('emb-meta').textContent = '';
      var which = $('emb-which').value;
      empty('emb-empty', which === 'final' ? 'No final embedding yet: it is stored when the experiment converges.'
        : 'No embedding yet: the first one is fitted when batch 1 completes.');
      return;
    }
    wrap.hidden = false;
    ['emb-x', 'emb-y', 'emb-size'].forEach(function (id) { $(id).parentNode.hidden = false; });
    empty('emb-empty', '');
    fillAxisSelect($('emb-x'), emb.dims, 0);
    fillAxisSelect($('emb-y'), emb.dims, Math.min(1, emb.dims - 1));
    var ax = +$('emb-x').value, ay = +$('emb-y').value;
    var ve = emb.varExp;
    var meta = emb.points.length + ' stimuli, ' + emb.dims + '-D';
    // A 'batch' fit with batch b chose batch b: it was fitted when batch b-1
    // completed; the final fit when its batch, the last, completed.
    if (emb.batch != null)
      meta += emb.kind === 'batch' ? ', fitted after batch ' + (emb.batch - 1) + ' (it chose batch ' + emb.batch + ')'
        : (emb.kind === 'final' ? ', final fit' : '') + ' after batch ' + emb.batch;
    if (num(emb.responses)) meta += ' on ' + fmtInt(emb.responses) + ' responses';
    if (num(emb.lambda)) meta += ', λ = ' + emb.lambda;
    if (num(ve[ax]) && num(ve[ay])) meta += '; axes hold ' + fmtPct(ve[ax]) + ' and ' + fmtPct(ve[ay]) + ' of the variance';
    $('emb-meta').textContent = meta;

    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(260, wrap.clientWidth), h = Math.round(Math.min(520, Math.max(260, w * 0.8)));
    canvas.style.width = w + 'px'; canvas.style.height = h + 'px';
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    var ctx = canvas.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = '#ffffff'; ctx.fillRect(0, 0, w, h);

    var size = +$('emb-size').value, pad = size / 2 + 28;
    var xs = emb.points.map(function (p) { return p.x[ax]; }), ys = emb.points.map(function (p) { return p.x[ay]; });
    var x0 = Math.min.apply(null, xs), x1 = Math.max.apply(null, xs);
    var y0 = Math.min.apply(null, ys), y1 = Math.max.apply(null, ys);
    if (x1 - x0 < 1e-12) { x0 -= 1; x1 += 1; }
    if (y1 - y0 < 1e-12) { y0 -= 1; y1 += 1; }
    var sx = function (v) { return pad + (v - x0) / (x1 - x0) * (w - 2 * pad); };
    var sy = function (v) { return h - pad - (v - y0) / (y1 - y0) * (h - 2 * pad); };

    // Axes through the origin (the embedding is centred, K·1 = 0), labelled.
    ctx.strokeStyle = '#d6dbe2'; ctx.lineWidth = 1;
    if (x0 < 0 && x1 > 0) { ctx.beginPath(); ctx.moveTo(sx(0), 8); ctx.lineTo(sx(0), h - 8); ctx.stroke(); }
    if (y0 < 0 && y1 > 0) { ctx.beginPath(); ctx.moveTo(8, sy(0)); ctx.lineTo(w - 8, sy(0)); ctx.stroke(); }
    ctx.fillStyle = '#4a5563'; ctx.font = '12px system-ui, sans-serif';
    ctx.textAlign = 'right'; ctx.fillText('dimension ' + (ax + 1) + ' →', w - 8, h - 8);
    ctx.save(); ctx.translate(14, 8); ctx.rotate(Math.PI / 2); ctx.textAlign = 'left';
    ctx.fillText('← dimension ' + (ay + 1), 0, 0); ctx.restore();

    state.hits = [];
    emb.points.forEach(function (p) {
      var cx = sx(p.x[ax]), cy = sy(p.x[ay]);
      var img = image(p.image);
      var r = size / 2;
      if (img) {
        ctx.drawImage(img, cx - r, cy - r, size, size);
        ctx.strokeStyle = '#ffffff'; ctx.lineWidth = 2; ctx.strokeRect(cx - r, cy - r, size, size);
        ctx.strokeStyle = '#6b7280'; ctx.lineWidth = 1; ctx.strokeRect(cx - r - 1, cy - r - 1, size + 2, size + 2);
      } else {
        ctx.fillStyle = '#2563eb';
        ctx.beginPath(); ctx.arc(cx, cy, 5, 0, 2 * Math.PI); ctx.fill();
        ctx.fillStyle = '#1f2937'; ctx.textAlign = 'left'; ctx.fillText(p.id, cx + 7, cy + 4);
      }
      state.hits.push({ x: cx, y: cy, r: Math.max(r, 6), p: p });
    });
    // What was drawn, for tests and scripts: points, and how many as thumbnails.
    canvas.setAttribute('data-points', String(emb.points.length));
    canvas.setAttribute('data-thumbnails', String(emb.points.filter(function (p) { return image(p.image); }).length));
  }

  function scatterTip(ev) {
    var canvas = $('emb-canvas'), tip = $('emb-tip');
    var rect = canvas.getBoundingClientRect();
    var mx = ev.clientX - rect.left, my = ev.clientY - rect.top;
    var hit = null;
    (state.hits || []).forEach(function (h) {
      if (Math.abs(mx - h.x) <= h.r && Math.abs(my - h.y) <= h.r) hit = h;
    });
    if (!hit) { tip.hidden = true; return; }
    var ax = +$('emb-x').value, ay = +$('emb-y').value;
    tip.textContent = hit.p.id + '  (' + fmtExp(hit.p.x[ax]) + ', ' + fmtExp(hit.p.x[ay]) + ')';
    tip.style.left = (hit.x + hit.r + 6) + 'px';
    tip.style.top = (hit.y - 10) + 'px';
    tip.hidden = false;
  }

  /* ----- funnel and participants ----- */

  /* Sessions still running: in training or in the experiment phase. */
  function inProgress(p) {
    if (p && p.in_progress == null && (num(p.training) || num(p.experiment)))
      p.in_progress = (p.training || 0) + (p.experiment || 0);
    return p;
  }

  function renderFunnel(s) {
    var p = s && inProgress(s.participants);
    var box = $('funnel');
    box.textContent = '';
    var started = p ? pick(p, ['started', 'total']) : null;
    if (!num(started) || started === 0) {
      empty('funnel-empty', 'No participant has started yet.');
      return;
    }
    empty('funnel-empty', '');
    var rows = [
      ['started', started, 'neutral'],
      ['failed training', p.rejected_training, 'bad'],
      ['rejected at validation', p.rejected_validation, 'bad'],
      ['accepted', p.accepted, 'good'],
      ['abandoned', p.abandoned, 'warn'],
      ['in progress', pick(p, ['in_progress', 'active']), 'neutral'],
    ];
    rows.forEach(function (r) {
      if (!num(r[1])) return;
      var row = el('div', { 'class': 'funnel-row' });
      row.appendChild(el('span', { 'class': 'funnel-label' }, r[0]));
      var bar = el('div', { 'class': 'funnel-bar' });
      var fill = el('div', { 'class': 'funnel-fill ' + r[2] });
      fill.style.width = (100 * r[1] / started).toFixed(1) + '%';
      bar.appendChild(fill);
      row.appendChild(bar);
      row.appendChild(el('span', { 'class': 'funnel-count' }, fmtInt(r[1]) + (r[0] === 'started' ? '' : ' · ' + fmtPct(r[1] / started))));
      box.appendChild(row);
    });
  }

  function renderParticipants(reply) {
    var list = Array.isArray(reply) ? reply : reply && reply.participants;
    var body = $('parts-table').tBodies[0];
    body.textContent = '';
    if (!list || !list.length) {
      $('parts-table').hidden = true;
      empty('parts-empty', list ? 'No participants yet.' : 'This server does not report participants.');
      return;
    }
    $('parts-table').hidden = false;
    empty('parts-empty', '');
    list = list.slice().sort(function (a, b) {
      return String(pick(b, ['started_at', 'created_at']) || '').localeCompare(String(pick(a, ['started_at', 'created_at']) || ''));
    }).slice(0, 50);
    list.forEach(function (p) {
      var tr = el('tr');
      tr.appendChild(el('td', { title: 'session ' + (p.session != null ? p.session : '') }, p.worker_id || '–'));
      var st = pick(p, ['outcome', 'state']) || '?';
      var cell = el('td');
      cell.appendChild(el('span', { 'class': 'pill state-' + st }, String(st).replace(/_/g, ' ')));
      tr.appendChild(cell);
      tr.appendChild(el('td', { 'class': 'num' }, fmtInt(pick(p, ['training_errors', 'training.errors']))));
      tr.appendChild(el('td', { 'class': 'num' }, fmtPct(pick(p, ['validation_consistency', 'validation.consistency']))));
      var done = pick(p, ['answered']), tot = pick(p, ['trials']);
      tr.appendChild(el('td', { 'class': 'num' }, fmtInt(done) + (num(tot) ? ' / ' + fmtInt(tot) : '')));
      tr.appendChild(el('td', null, fmtTime(pick(p, ['started_at', 'created_at']))));
      tr.appendChild(el('td', { 'class': 'num' }, fmtDuration(pick(p, ['duration_s']))));
      tr.appendChild(el('td', { 'class': 'small' }, pick(p, ['reason', 'outcome_reason']) || ''));
      body.appendChild(tr);
    });
  }

  /* ---------- server warnings and errors, batch fallbacks ---------- */

  // The selector cell of a batch: a batch its selector could not choose
  // says so, with the reason on hover and below.
  function selectorCell(b) {
    var td = el('td', null, b.selector || '–');
    if (b.fallback) {
      td.appendChild(document.createTextNode(' '));
      td.appendChild(el('span', { 'class': 'pill fallback', title: b.fallback }, 'fallback'));
      td.appendChild(el('div', { 'class': 'small muted' }, b.fallback));
    }
    // Chosen ahead, from part of the previous batch's responses (early start).
    var sc = b.schedule;
    if (sc && sc.early) {
      var why = 'chosen before batch ' + (b.index - 1) + ' completed, from ' +
        Math.round(100 * sc.batch_share) + '% of its responses';
      td.appendChild(document.createTextNode(' '));
      td.appendChild(el('span', { 'class': 'pill', title: why }, 'early'));
    }
    return td;
  }

  var LOG_RECENT_S = 600; // what the header badge counts as recent

  // status.server_log: {warnings, errors, recent: [{at, level, message}]}.
  function renderServerLog(s) {
    var lg = pick(s, ['server_log']), list = $('log-list'), badge = $('log-badge');
    list.textContent = '';
    var recent = lg && Array.isArray(lg.recent) ? lg.recent : [];
    if (!lg) {
      $('log-summary').textContent = 'This server does not report its warnings.';
      badge.hidden = true;
      return;
    }
    var now = Date.now(), nErr = 0, nWarn = 0;
    recent.forEach(function (e) {
      var t = Date.parse(e.at);
      if (isFinite(t) && now - t <= LOG_RECENT_S * 1000) { if (e.level === 'error') nErr++; else nWarn++; }
      var li = el('li');
      li.appendChild(el('span', { 'class': 'log-level ' + (e.level === 'error' ? 'error' : 'warn') }, e.level));
      li.appendChild(el('span', { 'class': 'muted' }, fmtTime(e.at) + ' '));
      li.appendChild(document.createTextNode(e.message || ''));
      list.appendChild(li);
    });
    $('log-summary').textContent = recent.length
      ? fmtInt(lg.errors) + ' errors and ' + fmtInt(lg.warnings) + ' warnings since the server started; the newest first.'
      : 'No warnings or errors since the server started.';
    badge.hidden = !(nErr || nWarn);
    badge.className = 'badge log-badge ' + (nErr ? 'log-error' : 'log-warn');
    badge.textContent = nErr ? nErr + (nErr === 1 ? ' error' : ' errors') + ' in 10 min'
      : nWarn + (nWarn === 1 ? ' warning' : ' warnings') + ' in 10 min';
  }

  // status.not_ready: what real participants still need (Prolific codes,
  // consent placeholders, study.contact), shown for as long as it holds.
  function renderNotReady(s) {
    var list = (s && s.not_ready) || [], ul = $('not-ready-list');
    ul.textContent = '';
    list.forEach(function (m) { var li = document.createElement('li'); li.textContent = m; ul.appendChild(li); });
    $('not-ready').hidden = !list.length;
  }

  /* ---------- refresh loop ---------- */

  function settle(p) { return p.then(function (v) { return { ok: true, v: v }; }, function (e) { return { ok: false, e: e }; }); }

  function refresh() {
    if (!state.token || state.refreshing) return Promise.resolve();
    state.refreshing = true;
    var names = ['status', 'batches', 'convergence', 'embedding', 'participants'];
    return Promise.all(names.map(function (n) { return settle(api(n)); })).then(function (res) {
      state.refreshing = false;
      var auth = res.filter(function (r) { return !r.ok && r.e instanceof AuthError; })[0];
      if (auth) { showLogin(auth.e.message); return; }
      showDashboard();
      var errs = res.map(function (r, i) { return r.ok ? null : names[i] + ': ' + (r.e && r.e.message || r.e); }).filter(Boolean);
      var banner = $('fetch-error');
      banner.hidden = !errs.length;
      banner.textContent = errs.length ? 'Some data could not be loaded — ' + errs.join('; ') : '';
      var v = function (i) { return res[i].ok ? res[i].v : null; };
      // /batches comes with adaptive selection (IG, triplets, embedding used);
      // status has the response counts. Merge the two by batch index.
      var status = v(0), conv = v(2);
      var counts = batchList(status && status.batches), batches = batchList(v(1));
      if (!batches.length) batches = counts;
      else batches.forEach(function (b) {
        var c = counts.filter(function (x) { return x.index === b.index; })[0];
        if (c) { b.accepted = c.accepted; b.needed = c.needed; b.total = c.total; if (b.triplets == null) b.triplets = c.triplets; }
      });
      state.embedding = v(3);
      document.body.classList.toggle('study-matching', !!status && status.kind === 'matching'); // admin.css
      renderStatus(status);
      renderServerLog(status);
      renderNotReady(status);
      renderFigureButtons(conv, state.embedding);
      renderBatches(batches);
      renderConvergence(convergenceSeries(conv, batches));
      renderTimeline(conv);
      renderLambda(lambdaCurve(conv, state.embedding));
      drawScatter();
      renderFunnel(status);
      renderParticipants(v(4));
      $('updated').textContent = 'updated ' + new Date().toLocaleTimeString();
      document.body.setAttribute('data-loaded', String(Date.now()));
    }, function (e) {
      state.refreshing = false;
      $('fetch-error').hidden = false;
      $('fetch-error').textContent = String(e);
    });
  }

  function stopTimer() { if (state.timer) clearInterval(state.timer); state.timer = null; }
  function startTimer() {
    stopTimer();
    var s = +$('refresh-interval').value;
    if (s > 0) state.timer = setInterval(function () { if (!document.hidden) refresh(); }, s * 1000);
  }

  /* ---------- downloads ---------- */

  // A figure button works once its data exist (the same tests as the
  // server's figures): otherwise it is disabled and says what it waits for.
  var FIGURE_WAIT = {
    embedding: 'No embedding yet: the first is fitted when batch 1 completes (with the random selector, at the end).',
    cv: 'No λ cross-validation yet: it runs on the final data when the config sets sampling.final_cv.',
    convergence: 'No convergence figure yet: it comes with the fit after batch 1 completes.',
  };
  function renderFigureButtons(conv, emb) {
    var series = (conv && conv.series) || [];
    var cv = pick(conv, ['lambda_cv']);
    var have = {
      embedding: !!(emb && (embeddingPoints(emb.final) || embeddingPoints(emb.current))),
      cv: !!(cv && Array.isArray(cv.lambda) && cv.lambda.length),
      convergence: series.some(function (r) { return num(r.mean_ig) || num(r.training_error) || num(r.cv_error); }),
    };
    document.querySelectorAll('[data-dl^="figures/"]').forEach(function (b) {
      var kind = b.getAttribute('data-dl').slice(8).split('.')[0];
      b.disabled = !have[kind];
      b.title = have[kind] ? '' : FIGURE_WAIT[kind];
    });
  }

  function download(btn) {
    var path = btn.getAttribute('data-dl'), file = btn.getAttribute('data-file');
    var status = $('dl-status');
    btn.disabled = true;
    status.textContent = 'Preparing ' + file + '…';
    fetch(API + 'admin/' + path, { headers: { 'Authorization': 'Bearer ' + state.token }, cache: 'no-store' })
      .then(function (r) {
        if (r.status === 401) return errorText(r).then(function (t) { throw new AuthError(t); });
        if (!r.ok) return errorText(r).then(function (t) { throw new Error(t || (r.status === 404 ? 'not available on this server' : String(r.status))); });
        var cd = r.headers.get('Content-Disposition') || '';
        var m = /filename="?([^";]+)"?/.exec(cd);
        if (m) file = m[1];
        return r.blob();
      })
      .then(function (blob) {
        var url = URL.createObjectURL(blob);
        var a = el('a', { href: url, download: file });
        document.body.appendChild(a);
        a.click();
        a.remove();
        setTimeout(function () { URL.revokeObjectURL(url); }, 10000);
        status.textContent = 'Downloaded ' + file + ' (' + (blob.size / 1024).toFixed(1) + ' kB).';
      })
      .catch(function (e) {
        if (e instanceof AuthError) { showLogin(e.message || 'The token was refused.'); return; }
        status.textContent = file + ': ' + (e.message || e);
      })
      .then(function () { btn.disabled = !!btn.title; }); // a figure still waiting stays disabled
  }

  /* ---------- wiring ---------- */

  function start(token) {
    state.token = token;
    sessionStorage.setItem(TOKEN_KEY, token);
    return refresh().then(function () { if (state.token) startTimer(); });
  }

  $('login-form').addEventListener('submit', function (ev) {
    ev.preventDefault();
    var t = $('token').value.trim();
    if (t) start(t);
  });
  $('sign-out').addEventListener('click', function () { showLogin(''); });
  $('refresh-now').addEventListener('click', function () { refresh(); });
  $('refresh-interval').addEventListener('change', startTimer);
  ['emb-which', 'emb-x', 'emb-y', 'emb-size'].forEach(function (id) { $(id).addEventListener('input', drawScatter); });
  $('emb-canvas').addEventListener('mousemove', scatterTip);
  $('emb-canvas').addEventListener('mouseleave', function () { $('emb-tip').hidden = true; });
  document.querySelectorAll('[data-dl]').forEach(function (b) { b.addEventListener('click', function () { download(b); }); });
  var resizeTimer = null;
  window.addEventListener('resize', function () {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(function () {
      Object.keys(state.charts).forEach(function (n) {
        var c = state.charts[n];
        c.plot.setSize({ width: Math.max(240, c.plot.root.parentNode.clientWidth - 4), height: c.plot.height });
      });
      drawScatter();
    }, 150);
  });

  var saved = sessionStorage.getItem(TOKEN_KEY);
  if (saved) start(saved); else showLogin('');
})();
