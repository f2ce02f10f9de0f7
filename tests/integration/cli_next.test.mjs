// cli_next.test.mjs: a NEXT export of the real shape (tests/fixtures/
// next_participant_responses.json: participant_responses by participant uid,
// target_indices as {"index", "label": center/left/right, "flag"}, the answer as
// index_winner, alg_label per query, unanswered queries without a winner or
// with null) is read: the centre is the head, nearer the winner than the other.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { BIN } from './helpers.mjs';

const FIXTURE = new URL('../fixtures/next_participant_responses.json', import.meta.url).pathname;
const queries = Object.values(JSON.parse(readFileSync(FIXTURE, 'utf8')).participant_responses).flat();
const answered = queries.filter((q) => q.index_winner !== undefined && q.index_winner !== null);

test('NEXT participant_responses: index_winner read, unanswered counted, alg_label counted and selectable', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-next-'));
  try {
    const r = spawnSync(BIN, ['fit', '--lambda', '1', '--out', join(dir, 'emb'), FIXTURE], { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    assert.equal(answered.length, 26);
    assert.match(r.stderr, new RegExp(`${queries.length} rows, ${answered.length} responses, 8 stimuli`));
    assert.match(r.stderr, new RegExp(`\\(${queries.length - answered.length} unanswered\\)`));
    assert.match(r.stderr, /responses by alg_label: RandomSampling 6, UncertaintySampling 5, CrowdKernel 5, STE 5, Test 5/);
    // the embedding agrees with what the participants said: centre nearer index_winner
    const js = JSON.parse(readFileSync(join(dir, 'emb.json'), 'utf8'));
    const at = (i) => js.coordinates[js.ids.indexOf(String(i))];
    const dist = (a, b) => Math.hypot(...a.map((x, c) => x - b[c]));
    for (const q of answered) {
      const c = q.target_indices.find((t) => t.label === 'center').index;
      const other = q.target_indices.find((t) => t.label !== 'center' && t.index !== q.index_winner).index;
      assert.ok(dist(at(c), at(q.index_winner)) < dist(at(c), at(other)), JSON.stringify(q.target_indices));
    }
    // the adaptive queries only, and the Test queries only
    const a = spawnSync(BIN, ['fit', '--alg-label', '!Test', '--lambda', '1', '--out', join(dir, 'a'), FIXTURE], { encoding: 'utf8' });
    assert.equal(a.status, 0, a.stderr);
    const notTest = answered.filter((q) => q.alg_label !== 'Test').length;
    assert.match(a.stderr, new RegExp(`, ${notTest} responses, `));
    assert.match(a.stderr, /alg_label not chosen/);
    const e = spawnSync(BIN, ['eval', '--alg-label', 'Test', '--embedding', join(dir, 'a.csv'), FIXTURE], { encoding: 'utf8' });
    assert.equal(e.status, 0, e.stderr);
    assert.match(e.stdout, /majority agreement/);
    // a label filter on a file that has none is an error, not a silent no-op
    const csv = join(dir, 'emb.csv');
    const bad = spawnSync(BIN, ['fit', '--alg-label', 'Test', '--format', 'odd', csv], { encoding: 'utf8' });
    assert.notEqual(bad.status, 0);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
