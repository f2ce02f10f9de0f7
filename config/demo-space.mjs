// demo-space.mjs: the demo's perceptual space (config/demo-space.json) from
// all the MERL votes of Lagunas et al. (SIGGRAPH 2019). Reads ../shared (the
// data are not in the repo); the result is committed, so tests need nothing.
//
//   node config/demo-space.mjs votes ../shared/data/merl100 build/merl100
//       -> build/merl100-votes.json (train + test answers, material names) and
//          build/merl100-names.txt (the 100 materials, alphabetical = the
//          answers' indices)
//   build/triad fit --format merl --names build/merl100-names.txt --lambda 75 \
//       --dims 0 --out build/merl100 build/merl100-votes.json
//   node config/demo-space.mjs subset build/merl100.json config/demo-stimuli.txt \
//       > config/demo-space.json
//
// λ = 75 gives the space's lowest leave-one-out image error on the demo
// (15.9/255 at 4 axes; λ 26: 16.8, 50: 16.4, 100: 16.1, 150: 16.5) and lies in
// the range `triad cv` prefers on these votes (one-SE rule: 50-100).
// subset keeps the demo metals' rows of the 100-material fit, centres them and
// turns them to their own principal axes (a rotation: every distance of the
// fit is kept), so that the first columns hold the most variance of the
// metals, as `triad space` expects; variance_explained is the metals' own.
import { readFileSync, readdirSync, writeFileSync } from 'node:fs';

const [cmd, a1, a2] = process.argv.slice(2);

function votes(dataDir, outPrefix) {
  const names = readdirSync(`${dataDir}/havran_stpeters`).filter((f) => f.endsWith('.png'))
    .map((f) => f.slice(0, -4)).sort();
  const answers = [], agreement = [];
  let n = 0;
  for (const part of ['train', 'test']) {
    const src = JSON.parse(readFileSync(`${dataDir}/answers_${part}.json`, 'utf8'));
    src.answers.forEach((a, q) => {
      answers.push(a.map((i) => names[i]));
      agreement.push(src.agreement[q]);
      n += src.agreement[q][0] + src.agreement[q][1];
    });
  }
  writeFileSync(`${outPrefix}-votes.json`, JSON.stringify({ answers, agreement }) + '\n');
  writeFileSync(`${outPrefix}-names.txt`, names.join('\n') + '\n');
  console.error(`demo-space: ${answers.length} answers, ${n} votes over ${names.length} materials`);
}

// Jacobi eigen-decomposition of a small symmetric matrix (rows of arrays).
function eigSym(A) {
  const n = A.length, V = A.map((_, i) => A.map((_, j) => (i === j ? 1 : 0)));
  A = A.map((r) => r.slice());
  for (let sweep = 0; sweep < 100; sweep++) {
    let off = 0;
    for (let p = 0; p < n; p++) for (let q = p + 1; q < n; q++) off += A[p][q] ** 2;
    if (off < 1e-30) break;
    for (let p = 0; p < n; p++) for (let q = p + 1; q < n; q++) {
      if (Math.abs(A[p][q]) < 1e-300) continue;
      const th = (A[q][q] - A[p][p]) / (2 * A[p][q]);
      const t = Math.sign(th || 1) / (Math.abs(th) + Math.sqrt(th * th + 1));
      const c = 1 / Math.sqrt(t * t + 1), s = t * c;
      for (let k = 0; k < n; k++) {
        const akp = A[k][p], akq = A[k][q];
        A[k][p] = c * akp - s * akq;
        A[k][q] = s * akp + c * akq;
      }
      for (let k = 0; k < n; k++) {
        const apk = A[p][k], aqk = A[q][k];
        A[p][k] = c * apk - s * aqk;
        A[q][k] = s * apk + c * aqk;
      }
      for (let k = 0; k < n; k++) {
        const vkp = V[k][p], vkq = V[k][q];
        V[k][p] = c * vkp - s * vkq;
        V[k][q] = s * vkp + c * vkq;
      }
    }
  }
  const order = A.map((_, i) => i).sort((i, j) => A[j][j] - A[i][i]);
  return { values: order.map((i) => Math.max(A[i][i], 0)), vectors: order.map((i) => V.map((r) => r[i])) };
}

function subset(fitPath, listPath) {
  const fit = JSON.parse(readFileSync(fitPath, 'utf8'));
  const keep = readFileSync(listPath, 'utf8').split('\n').map((l) => l.replace(/#.*/, '').trim()).filter(Boolean);
  const rows = keep.map((id) => {
    const i = fit.ids.indexOf(id);
    if (i < 0) throw new Error(`${id}: not in ${fitPath}`);
    return fit.coordinates[i];
  });
  const d = rows[0].length, n = rows.length;
  const mean = Array.from({ length: d }, (_, c) => rows.reduce((s, r) => s + r[c], 0) / n);
  const Y = rows.map((r) => r.map((v, c) => v - mean[c]));
  const C = Array.from({ length: d }, (_, a) => Array.from({ length: d }, (_, b) => Y.reduce((s, r) => s + r[a] * r[b], 0)));
  const { values, vectors } = eigSym(C);
  const total = values.reduce((s, v) => s + v, 0);
  const keepCols = values.filter((v) => v > 1e-12 * total).length;
  const coordinates = Y.map((r) => vectors.slice(0, keepCols).map((u) => Number(u.reduce((s, v, c) => s + v * r[c], 0).toPrecision(10))));
  const explained = values.slice(0, keepCols).map((v) => Number((v / total).toPrecision(10)));
  const out = {
    '//': `The ${n} demo metals' rows of a triad fit of all ${fit.responses} MERL votes (100 materials, lambda ${fit.lambda}, ${fit.dimensions} dimensions, training error ${fit.training_error.toFixed(4)}), centred and turned to the metals' principal axes; made by config/demo-space.mjs.`,
    ids: keep,
    dimensions: keepCols,
    coordinates,
    variance_explained: explained,
    lambda: fit.lambda,
    responses: fit.responses,
  };
  process.stdout.write(JSON.stringify(out, null, 1) + '\n');
  console.error(`demo-space: ${n} metals from ${fitPath}, ${keepCols} axes, variance ${explained.slice(0, 6).map((v) => (100 * v).toFixed(1) + '%').join(', ')}`);
}

if (cmd === 'votes' && a2) votes(a1, a2);
else if (cmd === 'subset' && a2) subset(a1, a2);
else {
  console.error('usage: node config/demo-space.mjs votes DATA_DIR OUT_PREFIX | subset FIT.json LIST.txt > demo-space.json');
  process.exit(2);
}
