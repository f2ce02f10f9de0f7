// demo-space.mjs: the MERL votes restricted to the demo's metals, for `triad fit`.
//
//   node config/demo-space.mjs ../shared/data/merl100/answers_train.json \
//        ../shared/data/merl100/havran_stpeters config/demo-stimuli.txt > build/demo-votes.json
//   build/triad fit --config config/demo.json --format merl --dims 0 --out config/demo-space build/demo-votes.json
//
// answers_train.json (Lagunas et al. 2019) names materials by their index in
// the alphabetical list of the 100 MERL images; this keeps the answers whose
// three materials are all in the demo list and writes them with names, so that
// `triad fit --config config/demo.json` maps them to the demo's stimulus order.
import { readFileSync, readdirSync } from 'node:fs';

const [answersPath, imageDir, listPath] = process.argv.slice(2);
if (!listPath) {
  console.error('usage: node config/demo-space.mjs ANSWERS.json IMAGE_DIR LIST.txt > votes.json');
  process.exit(2);
}
const all = readdirSync(imageDir).filter((f) => f.endsWith('.png')).map((f) => f.slice(0, -4)).sort();
const keep = new Set(readFileSync(listPath, 'utf8').split('\n').map((l) => l.replace(/#.*/, '').trim()).filter(Boolean));
for (const k of keep) if (!all.includes(k)) throw new Error(`${k}: not in ${imageDir}`);
const src = JSON.parse(readFileSync(answersPath, 'utf8'));
const answers = [], agreement = [];
src.answers.forEach((a, q) => {
  const names = a.map((i) => all[i]);
  if (names.every((n) => keep.has(n))) {
    answers.push(names);
    agreement.push(src.agreement[q]);
  }
});
console.error(`demo-space: ${answers.length} of ${src.answers.length} answers have all three materials among the ${keep.size} demo metals`);
process.stdout.write(JSON.stringify({ answers, agreement }) + '\n');
