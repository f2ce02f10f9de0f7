// cli_seen.test.mjs: `triad fit` and `triad cv` report and place the stimuli
// actually seen; the others are listed, never put at the origin
// (analysis/README.md, Stimuli that no response names).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdtempSync, writeFileSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { BIN } from './helpers.mjs';

const run = (dir, args) => spawnSync(BIN, args, { encoding: 'utf8', cwd: dir, timeout: 60000 });

test('an integer-indexed file holding only items 0, 50 and 84 has 3 stimuli', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-seen-'));
  try {
    writeFileSync(join(dir, 'r.csv'), 'head,near,far\n0,50,84\n50,0,84\n84,50,0\n0,50,84\n');
    const r = run(dir, ['fit', '--lambda', '1', '--out', 'emb', 'r.csv']);
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stderr, /, 3 stimuli,/);
    assert.match(r.stderr, /unseen, not placed: 1, 2, 3, .*\(82 in all\)/);
    const rows = readFileSync(join(dir, 'emb.csv'), 'utf8').trim().split('\n').slice(1);
    assert.deepEqual(rows.map((l) => l.split(',')[0]), ['0', '50', '84']);
    const js = JSON.parse(readFileSync(join(dir, 'emb.json'), 'utf8'));
    assert.deepEqual(js.ids, ['0', '50', '84']);
    assert.equal(js.unseen.length, 82);
    assert.equal(js.unseen[0], '1');
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('a 10-row subset of a 85-stimulus study places only the stimuli it shows', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-seen-'));
  try {
    const names = Array.from({ length: 85 }, (_, i) => `m${String(i).padStart(2, '0')}`);
    writeFileSync(join(dir, 'names.txt'), names.join('\n') + '\n');
    const rows = [];
    for (let q = 0; q < 10; q++) rows.push([names[2 * q], names[2 * q + 1], names[(2 * q + 2) % 20]].join(','));
    writeFileSync(join(dir, 'sub.csv'), 'head,near,far\n' + rows.join('\n') + '\n');
    const r = run(dir, ['fit', '--lambda', '1', '--names', 'names.txt', '--out', 'emb', 'sub.csv']);
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stderr, /, 20 stimuli,/);
    const csv = readFileSync(join(dir, 'emb.csv'), 'utf8').trim().split('\n').slice(1);
    assert.equal(csv.length, 20);
    assert.ok(csv.every((l) => l.split(',').slice(2).some((x) => Number(x) !== 0)), 'no point at the origin');
    const js = JSON.parse(readFileSync(join(dir, 'emb.json'), 'utf8'));
    assert.deepEqual(js.unseen, names.slice(20));
    // cv fits the same 20, and its embedding lists the same 65
    const cv = run(dir, ['cv', '--lambdas', '1,2', '--repeats', '2', '--names', 'names.txt', '--out', 'cv', 'sub.csv']);
    assert.equal(cv.status, 0, cv.stderr);
    assert.deepEqual(JSON.parse(readFileSync(join(dir, 'cv-embedding.json'), 'utf8')).unseen, names.slice(20));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
