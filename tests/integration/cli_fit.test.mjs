// cli_fit.test.mjs: `triad fit`, `triad cv` and `triad eval` end to end on small files.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync, spawnSync } from 'node:child_process';
import { mkdtempSync, writeFileSync, readFileSync, existsSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const BIN = process.env.TRIAD_BIN;

// Points on a line at positions 0..7 answer every triplet consistently.
function lineTriplets(names) {
  const rows = [];
  for (let a = 0; a < names.length; a++)
    for (let b = a + 1; b < names.length; b++)
      for (let c = b + 1; c < names.length; c++) {
        const d = (x, y) => Math.abs(x - y);
        const pairs = [[a, b, c, d(a, b)], [a, c, b, d(a, c)], [b, c, a, d(b, c)]];
        pairs.sort((p, q) => p[3] - q[3]);
        if (pairs[0][3] === pairs[1][3]) continue; // no clear answer
        rows.push([names[pairs[0][0]], names[pairs[0][1]], names[pairs[0][2]]]);
      }
  return rows;
}

test('fit writes CSV and JSON, eval scores held-out triplets', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-cli-'));
  try {
    const names = ['a0', 'a1', 'a2', 'a3', 'a4', 'a5', 'a6', 'a7'];
    const rows = lineTriplets(names);
    const train = rows.filter((_, i) => i % 4 !== 0), held = rows.filter((_, i) => i % 4 === 0);
    writeFileSync(join(dir, 'train.csv'), 'i,j,k\n' + train.map(r => r.join(',')).join('\n') + '\n');
    writeFileSync(join(dir, 'held.csv'), held.map(r => r.join(',')).join('\n') + '\n');
    const out = join(dir, 'emb');
    const r = spawnSync(BIN, ['fit', '--lambda', '0.5', '--out', out, join(dir, 'train.csv')],
                        { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stderr, /solved/);
    const csv = readFileSync(out + '.csv', 'utf8').trim().split('\n');
    assert.match(csv[0], /^id,index,dim_1/); // the server's embedding.csv layout
    assert.equal(csv.length, 1 + names.length);
    assert.equal(csv[1].split(',')[0], 'a0');
    const js = JSON.parse(readFileSync(out + '.json', 'utf8'));
    assert.deepEqual(js.ids, names);
    assert.equal(js.status, 'solved');
    assert.ok(js.training_error >= 0 && js.training_error <= 0.1, 'a fraction of majority triplets');
    assert.ok(js.gap <= 1e-4);
    assert.equal(js.coordinates.length, names.length);
    assert.ok(Math.abs(js.variance_explained.reduce((s, v) => s + v, 0) - 1) < 1e-9);
    // refined to the softmax model's most probable embedding unless --refine 0
    assert.match(r.stderr, /refined in \d+ steps: mean log-likelihood -?[0-9.]+ -> -?[0-9.]+/);
    assert.ok(js.refine_iterations > 1);
    const plain = spawnSync(BIN, ['fit', '--lambda', '0.5', '--refine', '0', '--out', out + '-plain',
                                  join(dir, 'train.csv')], { encoding: 'utf8' });
    assert.equal(plain.status, 0, plain.stderr);
    assert.doesNotMatch(plain.stderr, /refined/);
    const pj = JSON.parse(readFileSync(out + '-plain.json', 'utf8'));
    assert.equal(pj.refine_iterations, 0);
    assert.equal(pj.dimensions, js.dimensions);
    assert.notDeepEqual(pj.coordinates, js.coordinates);
    const ev = execFileSync(BIN, ['eval', '--format', 'odd', '--embedding', out + '.csv',
                             join(dir, 'held.csv')], { encoding: 'utf8' });
    const pct = Number(/majority agreement ([0-9.]+)%/.exec(ev)[1]);
    assert.ok(pct >= 90, ev);
    // the JSON embedding works too, and gives the same figure
    const ev2 = execFileSync(BIN, ['eval', '--format', 'odd', '--embedding', out + '.json', join(dir, 'held.csv')],
                             { encoding: 'utf8' });
    assert.equal(ev2, ev);
    // and so does the older id,x1.. layout (no index column), with CRLF lines
    const older = ['id,' + csv[0].split(',').slice(2).map((_, k) => 'x' + (k + 1)).join(',')]
      .concat(csv.slice(1).map(l => { const f = l.split(','); return [f[0], ...f.slice(2)].join(','); }));
    writeFileSync(join(dir, 'server-embedding.csv'), older.join('\r\n') + '\r\n');
    const ev3 = execFileSync(BIN, ['eval', '--format', 'odd', '--embedding', join(dir, 'server-embedding.csv'), join(dir, 'held.csv')],
                             { encoding: 'utf8' });
    assert.equal(ev3, ev);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('cv writes curves, plot and the embedding at the best lambda', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-cli-'));
  try {
    const names = ['p0', 'p1', 'p2', 'p3', 'p4', 'p5', 'p6'];
    writeFileSync(join(dir, 'r.csv'), lineTriplets(names).map(r => r.join(',')).join('\n'));
    const out = join(dir, 'cv');
    const r = spawnSync(BIN, ['cv', '--format', 'odd', '--lambdas', '0.1,1,10', '--repeats', '2',
                              '--out', out, join(dir, 'r.csv')], { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    const best = Number(r.stdout.trim());
    assert.ok([0.1, 1, 10].includes(best));
    const js = JSON.parse(readFileSync(out + '.json', 'utf8'));
    assert.deepEqual(js.lambda, [0.1, 1, 10]);
    assert.equal(js.best_lambda, best);
    assert.equal(js.validation_error_mean.length, 3);
    assert.ok(existsSync(out + '.png'));
    assert.equal(readFileSync(out + '.png').subarray(1, 4).toString(), 'PNG');
    assert.ok(existsSync(out + '-embedding.csv'));
    assert.equal(js.rule, 'one_se');
    assert.ok(js.validation_error_mean.every(v => v >= 0 && v <= 1), 'fractions');
    // triad plot: the same figures as the dashboard's downloads, in three formats
    for (const [kind, input, file] of [['cv', out + '.json', 'cv.pdf'], ['cv', out + '.json', 'cv.svg'],
                                       ['embedding', out + '-embedding.csv', 'emb.png'],
                                       ['embedding', out + '-embedding.json', 'emb.pdf']]) {
      const p = spawnSync(BIN, ['plot', kind, input, '--out', join(dir, file)], { encoding: 'utf8' });
      assert.equal(p.status, 0, p.stderr);
    }
    assert.equal(readFileSync(join(dir, 'cv.pdf')).subarray(0, 4).toString(), '%PDF');
    assert.match(readFileSync(join(dir, 'cv.svg'), 'utf8'), /<svg/);
    assert.equal(readFileSync(join(dir, 'emb.png')).readUInt32BE(16), 1800);
    let p = spawnSync(BIN, ['plot', 'embedding', out + '-embedding.json', '--dims', '1,40', '--out', join(dir, 'x.png')],
                      { encoding: 'utf8' });
    assert.equal(p.status, 1);
    assert.match(p.stderr, /dimensions 1 and 40/);
    p = spawnSync(BIN, ['plot', 'cv', out + '.json', '--out', join(dir, 'x.jpg')], { encoding: 'utf8' });
    assert.equal(p.status, 2);
    p = spawnSync(BIN, ['plot', 'cv', out + '-embedding.json', '--out', join(dir, 'x.png')], { encoding: 'utf8' });
    assert.equal(p.status, 1);
    assert.match(p.stderr, /cross-validation JSON needs/);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('bad input gives a clear error and a non-zero status', () => {
  const dir = mkdtempSync(join(tmpdir(), 'triad-cli-'));
  try {
    writeFileSync(join(dir, 'bad.csv'), '0,1,2\n0,1\n');
    let r = spawnSync(BIN, ['fit', '--format', 'odd', join(dir, 'bad.csv')], { encoding: 'utf8' });
    assert.equal(r.status, 1);
    assert.match(r.stderr, /bad\.csv:2: 2 fields/);
    // a headerless CSV is never guessed: the error shows the first row and asks for --format
    writeFileSync(join(dir, 'zappos.csv'), '12,40,7\n12,7,40\n');
    r = spawnSync(BIN, ['fit', join(dir, 'zappos.csv')], { encoding: 'utf8' });
    assert.equal(r.status, 1);
    assert.match(r.stderr, /first row: 12,40,7\).*--format odd.*--format classic/);
    // a head,close,far header is read as classic triplets, and the summary says so
    writeFileSync(join(dir, 'close.csv'), 'head,close,far\n0,1,2\n0,1,3\n1,2,3\n2,3,0\n3,2,1\n');
    r = spawnSync(BIN, ['fit', '--lambda', '1', '--out', join(dir, 'c'), join(dir, 'close.csv')],
                  { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stderr, /classic \(header head,close,far\): 5 rows, 5 responses, 4 stimuli/);
    r = spawnSync(BIN, ['fit', join(dir, 'missing.csv')], { encoding: 'utf8' });
    assert.equal(r.status, 1);
    assert.match(r.stderr, /missing\.csv/);
    r = spawnSync(BIN, ['fit'], { encoding: 'utf8' });
    assert.equal(r.status, 2);
    r = spawnSync(BIN, ['fit', '--format', 'nope', 'x'], { encoding: 'utf8' });
    assert.equal(r.status, 2);
    r = spawnSync(BIN, ['fit', '--refine', '-1', join(dir, 'close.csv')], { encoding: 'utf8' });
    assert.equal(r.status, 2);
    assert.match(r.stderr, /--refine >= 0/);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
