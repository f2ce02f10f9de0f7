// cli_outputs.test.mjs: no command writes over a file it reads (server/README.md,
// Outputs never overwrite inputs). Each case names an output that is one of the
// command's inputs, by the same path, another spelling, or a symlink; the
// command must refuse with a message, exit non-zero and leave the input as it was.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, writeFileSync, readFileSync, rmSync, symlinkSync, copyFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pngBuffer } from './png.mjs';
import { BIN } from './helpers.mjs';

function triplets(n) {
  const rows = ['i,j,k'];
  for (let a = 0; a < n; a++) for (let b = a + 1; b < n; b++) for (let c = b + 1; c < n; c++) rows.push(`s${a},s${b},s${c}`);
  return rows.join('\n') + '\n';
}

function refuses(dir, args, input, words = /refusing to write/) {
  const before = readFileSync(input);
  const r = spawnSync(BIN, args, { encoding: 'utf8', cwd: dir, timeout: 60000 });
  assert.notEqual(r.status, 0, `${args.join(' ')}: ${r.stderr}`);
  assert.match(r.stderr, words, args.join(' '));
  assert.ok(readFileSync(input).equals(before), `${input} is unchanged after ${args.join(' ')}`);
}

test('fit, cv, plot, space, stimuli, restore, import and reconcile refuse to write over their inputs', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-out-'));
  try {
    writeFileSync(join(dir, 'big1m.csv'), triplets(6));
    // fit: PREFIX.csv is the input, spelt the same, spelt otherwise, through a symlink
    refuses(dir, ['fit', '--lambda', '26', '--out', 'big1m', 'big1m.csv'], join(dir, 'big1m.csv'));
    mkdirSync(join(dir, 'sub'));
    refuses(dir, ['fit', '--out', './sub/../big1m', join(dir, 'big1m.csv')], join(dir, 'big1m.csv'));
    symlinkSync(join(dir, 'big1m.csv'), join(dir, 'link.csv'));
    refuses(dir, ['fit', '--out', 'link', 'big1m.csv'], join(dir, 'big1m.csv'));
    // cv: PREFIX.json, and PREFIX-embedding.csv
    writeFileSync(join(dir, 'r.json'), readFileSync(join(dir, 'big1m.csv')));
    refuses(dir, ['cv', '--format', 'odd', '--out', 'r', 'r.json'], join(dir, 'r.json'));
    copyFileSync(join(dir, 'big1m.csv'), join(dir, 'cv-embedding.csv'));
    refuses(dir, ['cv', '--lambdas', '1,2', '--repeats', '1', 'cv-embedding.csv'], join(dir, 'cv-embedding.csv'));
    // a real fit to plot and to make a space from
    const ok = spawnSync(BIN, ['fit', '--lambda', '1', '--out', 'emb', 'big1m.csv'], { encoding: 'utf8', cwd: dir });
    assert.equal(ok.status, 0, ok.stderr);
    mkdirSync(join(dir, 'img'));
    for (let i = 0; i < 6; i++) writeFileSync(join(dir, 'img', `s${i}.png`), pngBuffer(8, 8, () => [30 * i, 30 * i, 30 * i]));
    // plot: --out one of the thumbnails it draws
    refuses(dir, ['plot', 'embedding', 'emb.json', '--images', 'img', '--out', 'img/s2.png'], join(dir, 'img', 's2.png'));
    // space: -o a display image, or the embedding
    refuses(dir, ['space', 'image', '--embedding', 'emb.json', '--images', 'img', '--dims', '2', '--at', '0,0', '-o', 'img/s0.png'], join(dir, 'img', 's0.png'));
    // stimuli: DST_DIR = SRC_DIR
    refuses(dir, ['stimuli', 'img', './img', 's1', 's3'], join(dir, 'img', 's1.png'));
    // restore: the backup onto itself
    writeFileSync(join(dir, 'b.db'), 'not really a database');
    refuses(dir, ['restore', 'b.db', join(dir, 'b.db'), '--force'], join(dir, 'b.db'));
    // import, reconcile: FILE is the database they write
    const stimuli = [0, 1, 2, 3, 4, 5].map((i) => ({ id: `s${i}`, image: `s${i}.png` }));
    writeFileSync(join(dir, 'config.json'), JSON.stringify({ name: 'o', database: 'exp.db', static_dir: 'img', stimuli,
      training: [{ stimuli: ['s0', 's0', 's1'], pair: [0, 1] }], protocol: { training_trials: 1, test_trials: 4, validation_trials: 1 }, sampling: { batch_size: 8 } }));
    writeFileSync(join(dir, 'exp.db'), 'WorkerId,AssignmentId,AssignmentStatus\n');
    refuses(dir, ['import', 'config.json', 'exp.db'], join(dir, 'exp.db'));
    refuses(dir, ['reconcile', 'config.json', './exp.db'], join(dir, 'exp.db'));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
