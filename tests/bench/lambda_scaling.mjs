// lambda_scaling.mjs: the λ that cross-validation picks as the responses grow
// (the measurement behind sampling.lambda_power).  For a truth embedding
// (CSV id,index,dim_1..) and an observer noise, it draws W uniformly random
// triplets answered once each by the simulator's observer (|x_p - x_q| +
// noise·N(0,1) per pair, the smallest wins), runs `triad cv` on them, and
// prints W, the one-SE λ, the argmin λ and the rule's 26·(W/30000)^0.5.
//   node tests/bench/lambda_scaling.mjs TRUTH.csv NOISE [W,W,...]
// Skips (exit 0) when the truth file is missing.
import { execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';

const [truth, noiseArg, ws = '400,1000,2000,6000,20000'] = process.argv.slice(2);
if (!truth || !existsSync(truth)) {
  console.log(`lambda_scaling: no truth file (${truth || 'none given'}): skipped`);
  process.exit(0);
}
const BIN = process.env.TRIAD_BIN || fileURLToPath(new URL('../../build/triad', import.meta.url));
const noise = Number(noiseArg);
const X = readFileSync(truth, 'utf8').trim().split('\n').slice(1).map((l) => l.split(',').slice(2).map(Number));
const n = X.length;
let seed = 1;
const rnd = () => ((seed = (seed * 48271) % 2147483647) / 2147483647);
const gauss = () => Math.sqrt(-2 * Math.log(rnd())) * Math.cos(2 * Math.PI * rnd());
const dist = (a, b) => Math.hypot(...X[a].map((v, k) => v - X[b][k]));
const tmp = mkdtempSync(join(tmpdir(), 'lambda-scaling-'));
try {
  console.log('N W lambda_one_se lambda_argmin lambda_rule');
  for (const W of ws.split(',').map(Number)) {
    const lines = [];
    for (let t = 0; t < W; t++) {
      let a, b, c;
      do { a = Math.floor(rnd() * n); b = Math.floor(rnd() * n); c = Math.floor(rnd() * n); } while (a === b || b === c || a === c);
      const p = [[a, b, c], [a, c, b], [b, c, a]].map(([i, j, k]) => [dist(i, j) + noise * gauss(), i, j, k]).sort((x, y) => x[0] - y[0])[0];
      lines.push(`${p[1]},${p[2]},${p[3]}`);
    }
    const f = join(tmp, `r${W}.csv`);
    writeFileSync(f, lines.join('\n') + '\n');
    const out = execFileSync(BIN, ['cv', '--format', 'odd', '--lambdas', '0.25,0.5,1,2,4,8,16,32,64', '--repeats', '4', '--out', join(tmp, `cv${W}`), f], { encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
    const cv = JSON.parse(readFileSync(join(tmp, `cv${W}.json`), 'utf8'));
    const argmin = cv.argmin_lambda;
    console.log(n, W, cv.best_lambda, argmin, (26 * Math.sqrt(W / 30000)).toFixed(1));
    void out;
  }
} finally {
  rmSync(tmp, { recursive: true, force: true });
}
