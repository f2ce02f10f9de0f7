// match.test.mjs: the matching study (paper §7.2) against the real `triad serve`:
// the HTTP protocol and its errors, simulated matchers (`triad
// match-simulate`) whose operation logs must reproduce exactly in the
// exports, the analysis telling the conditions apart when the matchers
// differ (and not when they do not), and durability across kill -9.
// The space is the repository's demo space (config/demo-space.json and the
// St. Peter's renders in static/space/stpeters), not ../shared.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { mkdtempSync, writeFileSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { startServer, runFailing, api, admin, sleep, BIN } from './helpers.mjs';

const ROOT = new URL('../..', import.meta.url).pathname;
const METALS = JSON.parse(readFileSync(join(ROOT, 'config', 'demo-space.json'), 'utf8')).ids;

function makeStudy({ matching = {}, extra = {} } = {}) {
  const dir = mkdtempSync(join(tmpdir(), 'triad-match-'));
  const cfg = {
    name: 'match-it', kind: 'matching',
    listen: { address: '127.0.0.1', port: 0 },
    database: join(dir, 'match.db'), admin_token_env: 'TRIAD_TEST_TOKEN',
    static_dir: join(ROOT, 'static'),
    stimuli: METALS.map((id) => ({ id, image: `stimuli/merl-metals/${id}.png` })),
    // 3 of the demo's 4 axes: the points below are 3-D
    space: { embedding: join(ROOT, 'config', 'demo-space.json'), images: join(ROOT, 'static', 'space', 'stpeters'), dimensions: 3 },
    matching: {
      intro_min_ms: 150, image_size: 32,
      training: { start: 'gold-paint', target: 'nickel' },
      tasks: [
        { id: 'specular_shape', start: 'grease-covered-steel', target: 'ss440' },
        { id: 'intensity', start: 'silver-paint', target: 'black-oxidized-steel' },
        { id: 'glossy', start: 'aventurnine', target: 'chrome' },
      ],
      ...matching,
    },
    ...extra,
  };
  const config = join(dir, 'config.json');
  writeFileSync(config, JSON.stringify(cfg, null, 2));
  return { dir, config, cleanup: () => rmSync(dir, { recursive: true, force: true }) };
}

function matchSimulate(url, args) {
  return new Promise((resolve, reject) => {
    execFile(BIN, ['match-simulate', url, ...args], { timeout: 120000 }, (err, stdout, stderr) => {
      try { resolve({ code: err ? err.code : 0, out: JSON.parse(stdout), stderr }); } catch { reject(new Error(`match-simulate: ${stdout} ${stderr}`)); }
    });
  });
}

// RFC 4180 with quoted fields (the exports quote only what needs it).
function parseCsv(text) {
  const rows = [];
  for (const line of text.split('\r\n')) {
    if (!line) continue;
    const f = [];
    let cur = '', q = false;
    for (let i = 0; i < line.length; i++) {
      const c = line[i];
      if (q) { if (c === '"' && line[i + 1] === '"') { cur += '"'; i++; } else if (c === '"') q = false; else cur += c; }
      else if (c === '"') q = true;
      else if (c === ',') { f.push(cur); cur = ''; } else cur += c;
    }
    f.push(cur);
    rows.push(f);
  }
  const [head, ...body] = rows;
  return body.map((r) => Object.fromEntries(r.map((v, i) => [head[i], v])));
}

const post = (base, path, body) => api(base, 'POST', path, body);

test('matching protocol over HTTP: platforms, introduction, operations, finish, review, errors', async () => {
  const study = makeStudy({ matching: { intro_min_ms: 1500 } });
  const srv = await startServer(study.config);
  const base = srv.url;
  try {
    // the triplet endpoints have nothing to serve; the matching ones do
    let r0;
    r0 = await post(base, '/api/v1/sessions', { worker_id: 'W' });
    assert.equal(r0.status, 404);
    assert.match(r0.json.error.message, /matching study/);
    // MTurk preview and platform ids are checked as for triplet studies
    let r = await post(base, '/api/v1/match/sessions', { worker_id: 'W', assignment_id: 'ASSIGNMENT_ID_NOT_AVAILABLE' });
    assert.equal(r.json.error.code, 'preview');
    r = await post(base, '/api/v1/match/sessions', { worker_id: 'bad id!' });
    assert.equal(r.status, 400);
    r = await post(base, '/api/v1/match/sessions', { worker_id: 'W1', assignment_id: 'A1', hit_id: 'H', turk_submit_to: 'https://workersandbox.mturk.com/' });
    assert.equal(r.status, 201);
    const s = r.json.session, started = Date.now();
    r = await post(base, '/api/v1/match/sessions', { worker_id: 'W1', assignment_id: 'A1' });
    assert.equal(r.status, 200);
    assert.equal(r.json.session, s);
    assert.equal((await post(base, '/api/v1/match/sessions', { worker_id: 'W1', assignment_id: 'A2' })).json.error.code, 'repeat_worker');
    // the study info before the consent: the matching shape, and the repeat worker told there
    r = await api(base, 'GET', '/api/v1/study?worker_id=W1&assignment_id=A2');
    assert.equal(r.json.kind, 'matching');
    assert.equal(r.json.taken_part, true);
    assert.equal(r.json.trials, 6);
    assert.equal(r.json.consent_html, null); // no study.consent_file: the page's own text
    assert.equal((await api(base, 'GET', '/api/v1/study?worker_id=W1&assignment_id=A1')).json.taken_part, false, 'resumes');
    assert.equal((await api(base, 'GET', '/api/v1/study?worker_id=W2')).json.taken_part, false);
    assert.equal((await api(base, 'GET', '/api/v1/study')).json.taken_part, false);
    assert.equal((await api(base, 'GET', '/api/v1/match/sessions/' + '0'.repeat(48))).status, 404);
    r = await api(base, 'GET', `/api/v1/match/sessions/${s}`);
    assert.equal(r.json.phase, 'intro');
    assert.equal(r.json.dims, 3);
    assert.equal((await api(base, 'GET', `/api/v1/sessions/${s}/trial`)).status, 404); // not a triplet session
    assert.equal((await post(base, `/api/v1/match/sessions/${s}/intro`, {})).status, 425);
    assert.ok(r.json.intro_remaining_ms > 0);
    await sleep(1600 - (Date.now() - started));
    r = await post(base, `/api/v1/match/sessions/${s}/intro`, {});
    assert.equal(r.status, 200);
    assert.equal(r.json.phase, 'training');
    const tr = r.json.trial;
    assert.equal(tr.kind, 'training');
    assert.equal(tr.condition, 1);
    assert.equal(tr.target.length, 3);
    const ops = `/api/v1/match/sessions/${s}/ops`;
    const op = (seq, type, point, more = {}) => ({ seq, type, point, client_ms: 1e12 + seq, ...more });
    // malformed operations: each refused with a message, nothing stored
    for (const [body, words] of [
      [{ trial_id: tr.id, ops: [] }, 'ops must be'],
      [{ trial_id: tr.id, ops: [op(0, 'drag', [0, 0, 0], { axis: 0 })] }, 'type'],
      [{ trial_id: tr.id, ops: [op(0, 'grid', [0, 0], { axis: 0 })] }, 'point'],
      [{ trial_id: tr.id, ops: [op(0, 'grid', [0, 0, 'x'], { axis: 0 })] }, 'point'],
      [{ trial_id: tr.id, ops: [op(0, 'slider', [0, 0, 0])] }, 'axis'],
      [{ trial_id: tr.id, ops: [op(0, 'slider', [0, 0, 0], { axis: 3 })] }, 'axis'],
      [{ trial_id: tr.id, ops: [op(0, 'undo', [0, 0, 0]), op(2, 'redo', [0, 0, 0])] }, 'follow'],
      [{ trial_id: tr.id, ops: [{ seq: 0, type: 'undo', point: [0, 0, 0] }] }, 'client_ms'],
      [{ ops: [op(0, 'undo', [0, 0, 0])] }, 'trial_id'],
      [{ trial_id: tr.id, ops: [op(1, 'undo', [0, 0, 0])] }, 'gap'],
    ]) {
      r = await post(base, ops, body);
      assert.equal(r.status, 400, JSON.stringify(body));
      assert.match(r.json.error.message, new RegExp(words), r.text);
    }
    r = await api(base, 'POST', ops, '{"trial_id":', {});
    assert.equal(r.json.error.code, 'bad_json');
    r = await post(base, ops, { trial_id: 'nope', ops: [op(0, 'undo', [0, 0, 0])] });
    assert.equal(r.json.error.code, 'unknown_trial');
    // good operations, a retried request, a conflicting one
    const p1 = [0.1, 0.2, 0.05], p2 = [0.3, 0.2, 0.05];
    r = await post(base, ops, { trial_id: tr.id, ops: [op(0, 'grid', p1, { axis: 0, col: 3, step: 0.125 }), op(1, 'slider', p2, { axis: 0 })] });
    assert.equal(r.status, 200, r.text);
    assert.equal(r.json.next_seq, 2);
    r = await post(base, ops, { trial_id: tr.id, ops: [op(1, 'slider', p2, { axis: 0 }), op(2, 'undo', p1)] });
    assert.equal(r.json.next_seq, 3);
    r = await post(base, ops, { trial_id: tr.id, ops: [op(2, 'redo', p2)] });
    assert.equal(r.json.error.code, 'already_answered');
    // the final point must be the current one; then the tasks in a counterbalanced order
    const fin = `/api/v1/match/sessions/${s}/finish`;
    r = await post(base, fin, { trial_id: tr.id, point: p2 });
    assert.equal(r.status, 400);
    r = await post(base, fin, { trial_id: tr.id, point: p1, client_ms: 1e12 + 9 });
    assert.equal(r.status, 200, r.text);
    assert.equal(r.json.phase, 'tasks');
    assert.equal((await post(base, fin, { trial_id: tr.id })).status, 200); // a repeat
    assert.equal((await post(base, ops, { trial_id: tr.id, ops: [op(3, 'redo', p2)] })).json.error.code, 'not_current_trial');
    let state = r.json;
    const cells = new Set();
    while (state.phase === 'tasks') {
      const t = state.trial;
      cells.add(`${t.task}/${t.condition}`);
      assert.deepEqual(t.current, t.start);
      r = await post(base, ops, { trial_id: t.id, ops: [op(0, 'slider', t.target, { axis: 1 })] });
      assert.equal(r.status, 200);
      state = (await post(base, fin, { trial_id: t.id, point: t.target })).json;
    }
    assert.equal(cells.size, 6); // 3 tasks x 2 conditions
    assert.equal(state.phase, 'review');
    assert.equal(state.review.length, 6);
    const rate = `/api/v1/match/sessions/${s}/rating`;
    assert.equal((await post(base, rate, { trial_id: state.review[0].id, rating: 6 })).status, 400);
    assert.equal((await post(base, rate, { trial_id: tr.id, rating: 3 })).status, 404); // training is not rated
    for (const it of state.review) state = (await post(base, rate, { trial_id: it.id, rating: 4 })).json;
    assert.equal(state.phase, 'done');
    assert.equal(state.outcome, 'accepted');
    assert.match(state.completion_code, /^[0-9A-F]{10}$/);
    assert.equal(state.turk_submit_to, 'https://workersandbox.mturk.com');
    // the common participants export lists the matching participant
    r = await admin(base, '/api/v1/admin/participants');
    assert.equal(r.status, 200);
    assert.match(r.text, /W1/);
    r = await admin(base, '/api/v1/admin/export/assignments.csv');
    assert.match(r.text, /A1/);
    // admin endpoints need the token
    assert.equal((await api(base, 'GET', '/api/v1/admin/match/analysis')).status, 401);
    r = await admin(base, '/api/v1/admin/match/analysis');
    assert.equal(r.status, 200);
    assert.equal(r.json.trials.length, 6);
    for (const t of r.json.trials) {
      assert.equal(t.space_dist, 0);
      assert.equal(t.image_mse, 0);
      assert.equal(t.rating, 4);
      assert.equal(t.n_slider, 1);
    }
  } finally {
    await srv.stop();
    study.cleanup();
  }
});

test('a matching study without a space, with a GGX condition, or with a start beyond the box, does not start', async () => {
  let study = makeStudy({ extra: { space: {} } });
  let r = await runFailing(study.config);
  assert.notEqual(r.code, 0);
  assert.match(r.stderr, /needs a perceptual space/);
  study.cleanup();
  study = makeStudy({ matching: { conditions: ['grid_sliders', 'ggx'] } });
  r = await runFailing(study.config);
  assert.match(r.stderr, /matching\.conditions: .*GGX/);
  study.cleanup();
  study = makeStudy({ matching: { tasks: [{ id: 'a', target: [0, 0] }] } });
  r = await runFailing(study.config);
  assert.match(r.stderr, /2 coordinates but the space has 3 dimensions/);
  study.cleanup();
  // a start the editor could not show: beyond the box of the stimuli
  study = makeStudy({ matching: { tasks: [{ id: 'a', start: [0.1, 5, 0], target: 'chrome' }] } });
  r = await runFailing(study.config);
  assert.match(r.stderr, /matching\.tasks\[0\]\.start: coordinate 2 is 5, outside the space's box/);
  study.cleanup();
});

const byCondition = (tests, metric, task = null) => tests.find((t) => t.metric === metric && t.task === task);

test('simulated matchers: the logs reproduce in the exports, the analysis tells the conditions apart, kill -9 loses nothing', async () => {
  const study = makeStudy();
  const log = join(study.dir, 'ops.jsonl');
  let srv = await startServer(study.config);
  try {
    // grid + sliders matchers perceive well; sliders-only ones poorly
    const sim = await matchSimulate(srv.url, ['--workers', '8', '--concurrency', '4', '--seed', '5', '--noise1', '0.01',
      '--noise3', '0.08', '--think1-ms', '2', '--think3-ms', '6', '--log', log]);
    assert.equal(sim.code, 0, sim.stderr);
    assert.equal(sim.out.completed, 8);
    const logged = readFileSync(log, 'utf8').trim().split('\n').map((l) => JSON.parse(l));
    assert.equal(logged.length, sim.out.ops);
    // kill -9: every acknowledged operation is on disk
    await srv.stop('SIGKILL');
    srv = await startServer(study.config);
    const csv = parseCsv((await admin(srv.url, '/api/v1/admin/export/match_ops.csv')).text);
    assert.equal(csv.length, logged.length);
    const key = (w, t, s) => `${w}/${t}/${s}`;
    const rows = new Map(csv.map((r) => [key(r.worker_id, r.trial, r.seq), r]));
    const types = new Set();
    for (const { worker_id, trial_id, op } of logged) {
      const row = rows.get(key(worker_id, trial_id, op.seq));
      assert.ok(row, `operation ${worker_id} ${trial_id} ${op.seq} is missing from the export`);
      assert.equal(row.type, op.type);
      types.add(op.type);
      assert.equal(Number(row.client_ms), op.client_ms);
      op.point.forEach((x, i) => assert.equal(Number(row[`x${i}`]), x));
      if (op.axis !== undefined) assert.equal(Number(row.axis), op.axis);
      if (op.col !== undefined) assert.equal(Number(row.col), op.col);
    }
    assert.deepEqual([...types].sort(), ['grid', 'redo', 'slider', 'undo']);
    const an = (await admin(srv.url, '/api/v1/admin/match/analysis')).json;
    assert.equal(an.trials.length, 8 * 6);
    assert.equal(an.curves.length, 8 * 6);
    for (const c of an.curves) {
      assert.equal(c.t_s.length, c.space_dist.length);
      assert.equal(c.t_s.length, c.cuberoot.length);
      assert.ok(c.cuberoot.every((v) => v >= 0));
    }
    // the dashboard's cheap curves: the same distances, no image metric per operation
    const cheap = (await admin(srv.url, '/api/v1/admin/match/analysis?curves=space')).json;
    cheap.curves.forEach((c, i) => {
      assert.deepEqual(c.space_dist, an.curves[i].space_dist);
      assert.ok(c.cuberoot.every((v) => v === null));
    });
    for (const metric of ['space_dist', 'param_mse', 'rating']) {
      const t = byCondition(an.tests, metric);
      assert.equal(t.n, 8);
      assert.ok(t.p_w < 0.05 && t.p_t < 0.05, `${metric}: ${JSON.stringify(t)}`);
      assert.equal(t.exact, true);
      if (metric !== 'rating') assert.ok(t.mean_a < t.mean_b);
    }
    assert.ok(byCondition(an.tests, 'image_mse').mean_a < byCondition(an.tests, 'image_mse').mean_b);
    const trialsCsv = parseCsv((await admin(srv.url, '/api/v1/admin/export/match_trials.csv')).text);
    assert.equal(trialsCsv.length, 48);
    const json = JSON.parse((await admin(srv.url, '/api/v1/admin/export/match.json')).text);
    assert.equal(json.study.trials.length, 8 * 7); // with the training trials
    assert.equal(json.analysis.trials.length, 48);
  } finally {
    await srv.stop();
    study.cleanup();
  }
});

test('simulated matchers that do not differ: no difference found', async () => {
  const study = makeStudy();
  const srv = await startServer(study.config);
  try {
    const sim = await matchSimulate(srv.url, ['--workers', '8', '--concurrency', '4', '--seed', '11', '--noise1', '0.04',
      '--noise3', '0.04', '--slider-share', '1', '--think1-ms', '1', '--think3-ms', '1']);
    assert.equal(sim.code, 0, sim.stderr);
    const an = (await admin(srv.url, '/api/v1/admin/match/analysis?curves=0')).json;
    assert.equal(an.curves, undefined);
    const t = byCondition(an.tests, 'space_dist');
    assert.equal(t.n, 8);
    assert.ok(t.p_w > 0.05, JSON.stringify(t));
  } finally {
    await srv.stop();
    study.cleanup();
  }
});
