// simulate.test.mjs: `triad simulate` worker types against a real server:
// diligent workers answer from the --truth file (checked in the export),
// inconsistent ones fail validation, random clickers fail training.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFile } from 'node:child_process';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { makeExperiment, startServer, admin, parseCsv, BIN, TOKEN } from './helpers.mjs';

function simulate(url, args) {
  return new Promise((resolve, reject) => {
    execFile(BIN, ['simulate', url, ...args], { timeout: 60000, env: { ...process.env, TRIAD_ADMIN_TOKEN: TOKEN } }, (err, stdout, stderr) => {
      try { resolve({ code: err ? err.code : 0, out: JSON.parse(stdout), stderr }); } catch { reject(new Error(`simulate: ${stdout} ${stderr}`)); }
    });
  });
}

test('diligent workers follow the truth file; inconsistent ones fail validation; random ones fail training', async () => {
  const exp = makeExperiment({
    n: 8,
    // The paper's rule: two repeats are too few for the fair rule to reject
    // an inconsistent worker (server/README.md "Screening").
    protocol: { delay_ms: 5, training_trials: 4, training_max_errors: 0, test_trials: 6, validation_trials: 2, validation_min_consistency: 1, screening: 'paper' },
    sampling: { selector: 'random', batch_size: 56, responses_per_triplet: 3, max_iterations: 1, seed: 4 },
  });
  // 1-D truth with distinct gaps: every triplet has one clear closest pair.
  const pos = [0, 1, 3, 7, 15, 31, 63, 127];
  const truth = join(exp.dir, 'truth.csv');
  // In the server's embedding.csv layout (id,index,dim_1): the index column
  // is skipped, so values that would swamp every distance change nothing.
  writeFileSync(truth, 'id,index,dim_1\n' + pos.map((x, i) => `s${i},${1000 * (7 - i)},${x}`).join('\n') + '\n');
  const srv = await startServer(exp.config);
  try {
    const d = await simulate(srv.url, ['--workers', '6', '--type', 'diligent', '--truth', truth, '--concurrency', '2', '--seed', '1', '--prefix', 'D', '--quiet']);
    assert.equal(d.code, 0, d.stderr);
    assert.equal(d.out.outcomes.accepted, 6);
    assert.equal(d.out.answers, 6 * (4 + 6 + 2));
    const i = await simulate(srv.url, ['--workers', '3', '--type', 'inconsistent', '--truth', truth, '--seed', '2', '--prefix', 'I', '--quiet']);
    assert.equal(i.out.outcomes.rejected_validation, 3);
    const r = await simulate(srv.url, ['--workers', '6', '--type', 'random', '--seed', '3', '--prefix', 'R', '--quiet']);
    // Passing 4 training trials by chance: (1/3)^4 per worker.
    assert.ok(r.out.outcomes.rejected_training >= 4 && r.out.outcomes.accepted <= 1, JSON.stringify(r.out));
    assert.equal(r.out.types.random.sessions, 6);
    const rows = parseCsv((await admin(srv.url, '/api/v1/admin/export/responses.csv?cleaned=1')).text);
    // (a random clicker may, rarely, pass training and validation by luck)
    const dil = rows.filter((x) => x.worker_id.startsWith('D'));
    assert.equal(dil.filter((x) => x.kind === 'test').length, 36);
    assert.ok(rows.every((x) => x.worker_id.startsWith('D') || x.worker_id.startsWith('R')));
    for (const row of dil) {
      const ids = [row.stimulus_0, row.stimulus_1, row.stimulus_2];
      const x = (s) => pos[Number(s.slice(1))];
      let best = null;
      for (const [p, q] of [[0, 1], [0, 2], [1, 2]]) {
        const dist = Math.abs(x(ids[p]) - x(ids[q]));
        if (!best || dist < best.dist) best = { dist, pair: [ids[p], ids[q]].sort().join(' ') };
      }
      assert.equal([row.chosen_a, row.chosen_b].sort().join(' '), best.pair);
    }
  } finally {
    await srv.stop();
    exp.cleanup();
  }
});
