// init.test.mjs: a researcher's own study from start to finish
// (config/README.md): `triad init` on generated images, `triad serve` on the
// folder it made (the page from the installed static/, the stimuli from the
// study), a simulated crowd to `converged`; and the start-up check of every
// referenced file.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile, spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, readdirSync, rmSync, unlinkSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { startServer, runFailing, admin, api, sleep, BIN, TOKEN } from './helpers.mjs';
import { writeStimulus } from './png.mjs';

const STATIC = fileURLToPath(new URL('../../static', import.meta.url));

function init(dir, args) {
  return spawnSync(BIN, ['init', dir, ...args], { encoding: 'utf8' });
}

function images(dir, n, size) {
  mkdirSync(dir, { recursive: true });
  return Array.from({ length: n }, (_, i) => {
    const f = join(dir, `img-${i}.png`);
    writeStimulus(f, i, n, size);
    return f;
  });
}

test('triad init sizes the study from N; serve checks every file; a simulated crowd converges', { timeout: 600000 }, async () => {
  const tmp = mkdtempSync(join(tmpdir(), 'triad-init-'));
  try {
    const src = images(join(tmp, 'mine'), 8, 640);
    const dir = join(tmp, 'study');
    const r = init(dir, ['--color', '--static', STATIC, '--title', 'Disc study', '--stimuli', ...src]);
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stdout, /8 colour stimuli \(8 also at 2x\), 56 triplets/);
    // The folder: stimuli (1x and 2x), texts, config; never the page.
    const files = readdirSync(dir).sort();
    assert.deepEqual(files, ['config.json', 'consent.html', 'instructions.html', 'stimuli']);
    assert.equal(readdirSync(join(dir, 'stimuli')).length, 16);
    const png = readFileSync(join(dir, 'stimuli', 'img-3.png'));
    assert.equal(png.readUInt32BE(16), 298, '1x width');
    assert.equal(png[25], 2, 'colour kept (RGB)');
    assert.equal(readFileSync(join(dir, 'stimuli', 'img-3@2x.png')).readUInt32BE(16), 596, '2x width');
    const cfg = JSON.parse(readFileSync(join(dir, 'config.json'), 'utf8'));
    // N = 8: 56 triplets, half of them (28) per participant, one batch of all
    // of them (a second could ask nothing new, so the random selector); the
    // budget of 2 x 56 asks of 5 answers becomes 10 answers per triplet:
    // 56 x 10 / 28 = 20 participants.
    assert.equal(cfg.protocol.test_trials, 28);
    assert.equal(cfg.protocol.validation_trials, 3);
    assert.equal(cfg.protocol.validation_min_consistency, 0.66);
    assert.equal(cfg.sampling.batch_size, 56);
    assert.equal(cfg.sampling.responses_per_triplet, 10);
    assert.equal(cfg.sampling.max_iterations, 1);
    assert.equal(cfg.sampling.selector, 'random');
    assert.match(cfg.sampling['// batch_size'], /a batch takes exactly 20 accepted participants/);
    assert.match(cfg.sampling['// max_iterations'], /1 batches x 20 participants = 20/);
    assert.equal(cfg.training.length, 10);
    for (const t of cfg.training) {
      const odd = 3 - t.pair[0] - t.pair[1];
      assert.equal(t.stimuli[t.pair[0]], t.stimuli[t.pair[1]], 'two copies of one stimulus');
      assert.notEqual(t.stimuli[odd], t.stimuli[t.pair[0]], 'and a different third');
    }
    assert.equal(cfg.study.title, 'Disc study');
    assert.equal(cfg.static_dir, STATIC);
    // N = 20: 1140 triplets, batches of 400: only 2 batches can ask new triplets,
    // so the budget of 2280 asks needs 15 answers per triplet.
    const big = init(join(tmp, 'n20'), ['--static', STATIC, '--size', '16', '--stimuli', ...images(join(tmp, 'n20src'), 20, 16)]);
    assert.equal(big.status, 0, big.stderr);
    const c20 = JSON.parse(readFileSync(join(tmp, 'n20', 'config.json'), 'utf8'));
    assert.deepEqual([c20.protocol.test_trials, c20.sampling.batch_size, c20.sampling.max_iterations, c20.sampling.responses_per_triplet],
      [100, 400, 2, 15]);
    // Up to 60 stimuli an adaptive study takes the top of the EPIG ranking.
    assert.deepEqual([c20.sampling.selector, c20.sampling.epig_targets, c20.sampling.sample_power], ['adaptive', 500, 0]);
    // and from 61 on the information gain, drawn in proportion.
    const n61 = init(join(tmp, 'n61'), ['--static', STATIC, '--size', '16', '--stimuli', ...images(join(tmp, 'n61src'), 61, 16)]);
    assert.equal(n61.status, 0, n61.stderr);
    const c61 = JSON.parse(readFileSync(join(tmp, 'n61', 'config.json'), 'utf8'));
    assert.deepEqual([c61.sampling.selector, c61.sampling.epig_targets, c61.sampling.sample_power], ['adaptive', 0, 1]);
    // Grey by default.
    const g = init(join(tmp, 'grey'), ['--static', STATIC, '--stimuli', ...src.slice(0, 3)]);
    assert.equal(g.status, 0, g.stderr);
    assert.equal(readFileSync(join(tmp, 'grey', 'stimuli', 'img-0.png'))[25], 0, 'grey PNG');
    // Bad input changes nothing.
    const again = init(dir, ['--static', STATIC, '--stimuli', ...src]);
    assert.equal(again.status, 1);
    assert.match(again.stderr, /not an empty folder; nothing was changed/);
    assert.equal(init(join(tmp, 'few'), ['--static', STATIC, '--stimuli', src[0], src[1]]).status, 2);
    const dup = init(join(tmp, 'dup'), ['--static', STATIC, '--stimuli', src[0], src[1], src[0]]);
    assert.match(dup.stderr, /two images are named img-0\.png/);
    assert.equal(existsSync(join(tmp, 'dup')), false);

    // Quick enough for a test: short delay, no final cross-validation, a free port.
    cfg.protocol.delay_ms = 5;
    cfg.sampling.final_cv = false;
    cfg.sampling.seed = 3;
    cfg.listen.port = 0;
    cfg.admin_token_env = 'TRIAD_TEST_TOKEN';
    cfg.study.break_every = 20;
    cfg.study.contact = 'Dr. Example, study@example.org';
    writeFileSync(join(dir, 'config.json'), JSON.stringify(cfg, null, 2));

    // Start-up check: a missing stimulus, consent text, or page file is named.
    unlinkSync(join(dir, 'stimuli', 'img-5@2x.png'));
    let bad = await runFailing(join(dir, 'config.json'));
    assert.equal(bad.code, 1);
    assert.match(bad.stderr, /stimuli\[5\]\.image_2x: no such file: .*img-5@2x\.png/);
    writeStimulus(join(dir, 'stimuli', 'img-5@2x.png'), 5, 8, 596);
    rmSync(join(dir, 'consent.html'));
    bad = await runFailing(join(dir, 'config.json'));
    assert.match(bad.stderr, /study\.consent_file: no such file: .*consent\.html/);
    writeFileSync(join(dir, 'consent.html'), '<p>My consent text.</p>\n');
    const page = mkdtempSync(join(tmp, 'page-'));
    writeFileSync(join(page, 'index.html'), '<link rel="stylesheet" href="gone.css"><script src="triad.js"></script>');
    writeFileSync(join(page, 'triad.js'), '');
    writeFileSync(join(dir, 'other.json'), JSON.stringify({ ...cfg, static_dir: page }, null, 2));
    bad = await runFailing(join(dir, 'other.json'));
    assert.match(bad.stderr, /static_dir: index\.html links gone\.css, which is missing/);
    writeFileSync(join(dir, 'other.json'), JSON.stringify({ ...cfg, stimuli_dir: '.' }, null, 2));
    bad = await runFailing(join(dir, 'other.json'));
    assert.match(bad.stderr, /stimuli\[0\]\.image: no such file/);
    writeFileSync(join(dir, 'other.json'), JSON.stringify({ ...cfg, stimuli_dir: '.', stimuli: cfg.stimuli.map((s) => ({ id: s.id, image: 'stimuli/' + s.image })) }, null, 2));
    bad = await runFailing(join(dir, 'other.json'));
    assert.match(bad.stderr, /database: .* lies in a served folder/);

    const srv = await startServer(join(dir, 'config.json'), { timeoutMs: 60000 });
    try {
      assert.match(srv.stdout(), /prolific study URL: http:\/\/127\.0\.0\.1:\d+\/\?PROLIFIC_PID=\{\{%PROLIFIC_PID%\}\}&STUDY_ID=\{\{%STUDY_ID%\}\}&SESSION_ID=\{\{%SESSION_ID%\}\}/);
      // The page is the installed one, the pictures the study's own.
      const html = await fetch(srv.url + '/');
      assert.equal(html.status, 200);
      assert.match(await html.text(), /triad\.js/);
      const img = await fetch(srv.url + '/study/img-0.png');
      assert.equal(img.status, 200);
      assert.equal(img.headers.get('content-type'), 'image/png');
      for (const p of ['/study/../config.json', '/study/config.json', '/study/study.db', '/config.json'])
        assert.equal((await fetch(srv.url + p)).status, 404, p);
      const info = await api(srv.url, 'GET', '/api/v1/study');
      assert.equal(info.status, 200);
      assert.equal(info.json.title, 'Disc study');
      assert.equal(info.json.consent_html, '<p>My consent text.</p>\n');
      assert.match(info.json.instructions_html, /three pictures/);
      assert.equal(info.json.contact, 'Dr. Example, study@example.org');
      // (10 + 28 + 3) trials x (5 ms + 4 s) + 2 min = 4.7 -> 5 minutes
      assert.equal(info.json.estimated_minutes, 5);
      assert.deepEqual(info.json.preview, ['study/img-0.png', 'study/img-1.png', 'study/img-2.png']);
      assert.deepEqual(info.json.preview_2x, ['study/img-0@2x.png', 'study/img-1@2x.png', 'study/img-2@2x.png']);
      assert.equal(info.json.accepting, true);
      assert.equal(info.json.taken_part, false);
      assert.equal(info.json.break_every, 20);

      // A trial's images on the wire: opaque URLs, 298 px, and 596 px at @2x
      // (srcset), each size padded to one length (Content-Length tells nothing).
      const sess = await api(srv.url, 'POST', '/api/v1/sessions', { worker_id: 'WIRE1', platform: 'none' });
      assert.equal(sess.status, 201, sess.text);
      const tr = (await api(srv.url, 'GET', `/api/v1/sessions/${sess.json.session}/trial`)).json.trial;
      assert.equal(tr.images_2x.length, 3);
      const lens = { 1: new Set(), 2: new Set() };
      for (let p = 0; p < 3; p++) {
        for (const [scale, url] of [[1, tr.images[p]], [2, tr.images_2x[p]]]) {
          assert.match(url, scale === 2 ? /\/images\/\d@2x$/ : /\/images\/\d$/);
          const b = Buffer.from(await (await fetch(srv.url + '/' + url)).arrayBuffer());
          assert.equal(b.readUInt32BE(16), 298 * scale, url);
          lens[scale].add(b.length);
        }
      }
      assert.equal(lens[1].size, 1, 'one length for every 1x image');
      assert.equal(lens[2].size, 1, 'one length for every 2x image');

      // The crowd: 20 accepted participants (and a few more, refused at the end).
      // No config warning at start (config_warn.c) for what init chose; of
      // what real participants need (config_ready.c) only the Prolific codes
      // are missing (contact and consent were filled in above).
      const warns = srv.stderr().split('\n').filter((l) => / warn /.test(l));
      assert.deepEqual(warns.map((l) => l.replace(/^.*NOT READY FOR PARTICIPANTS: (prolific):.*$/, '$1')), ['prolific'], srv.stderr());
      const sim = await new Promise((resolve) => {
        execFile(BIN, ['simulate', srv.url, '--workers', '26', '--type', 'diligent', '--noise', '0.05', '--concurrency', '3', '--seed', '5', '--quiet'],
          { timeout: 500000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => resolve({ err, stdout, stderr }));
      });
      let status;
      for (let i = 0; i < 600; i++) {
        status = JSON.parse((await admin(srv.url, '/api/v1/admin/status')).text);
        if (status.experiment && status.experiment.state === 'converged') break;
        await sleep(250);
      }
      assert.equal(status.experiment.state, 'converged', JSON.stringify(status) + sim.stderr);
      assert.ok(JSON.parse(sim.stdout).outcomes.accepted >= 19, sim.stdout); // (+ WIRE1's session, unfinished)
      const batches = JSON.parse((await admin(srv.url, '/api/v1/admin/batches')).text).batches;
      assert.equal(batches.length, 1);
      assert.ok(batches[0].triplets.every((t) => t.accepted >= 10));
      // A finished study says so before consent.
      const done = await api(srv.url, 'GET', '/api/v1/study?worker_id=NEWCOMER');
      assert.equal(done.json.accepting, false);
      const seen = await api(srv.url, 'GET', '/api/v1/study?worker_id=' + encodeURIComponent(JSON.parse((await admin(srv.url, '/api/v1/admin/participants')).text).participants[0].worker_id));
      assert.equal(seen.json.taken_part, true);
    } finally {
      await srv.stop();
    }
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});
