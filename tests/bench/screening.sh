#!/bin/sh
# screening.sh [cells...]: how often each simulated worker type is rejected,
# through the real server, with the fair screening rule (server/README.md
# "Screening") and the paper's, on 5-D truths fitted from the MERL votes.
#
# It fits the truth itself from ../shared/data/merl100 (or $TRIAD_SHARED)
# with `triad fit --format merl --dims 5` (N = 100, and N = 39 as the rows
# round(k*100/39)), calibrates the observer noise to 95%, 87.5% and 75%
# agreement with the noise-free truth on random triplets (Monte Carlo, 40k
# triplets), and skips cleanly without the data.  Each cell runs one server
# (the real renders as stimuli, 10 obvious training triplets, 10 training +
# 100 test + 10 validation trials, delay_ms 1, batches of 400 x 5) and
# `triad simulate --truth` with a crowd of 90% diligent, 5% random and 5%
# inconsistent workers until BATCHES batches are complete; it prints per
# cell the rejections per type, where they happened (training or at the
# end), the sessions paid per accepted session, and the rejections of
# honest workers per batch.  A benchmark: figures, nothing is pass/fail.
#
# A cell is N:selector:agreement:seed:rule[:bots|:imagebots], e.g. 39:random:0.875:1:fair;
# with :bots, 8 each of imagebot (a memoriser that passes training, as a
# perceptual-hash bot does), memoriser (answers at random, repeats its
# answers), inconsistent and biased (clicks the first two images 80% of the
# time) workers play alongside the crowd once batch 2 is out (a crowd and a
# fit to judge them by); with :imagebots, 10% of the crowd itself are imagebots,
# arriving throughout the study (also late in a batch, without anchors).
# Without arguments: both N, both selectors, the three agreements, seeds 1
# and 2, rule fair; the paper's rule for random at 87.5%; the bots cells.
# Env: BATCHES (default 3; N = 100 uses BATCHES100, default 2), TRIAD_BIN,
# KEEP=1 keeps the folders (under $TMPDIR).
set -eu
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=${TRIAD_BIN:-$ROOT/build/triad}
SHARED=${TRIAD_SHARED:-$ROOT/../shared}
DATA=$SHARED/data/merl100
if [ ! -f "$DATA/answers_train.json" ] || [ ! -d "$DATA/havran_ennis" ]; then
  echo "screening.sh: skipped: no MERL votes at $DATA (set TRIAD_SHARED)"
  exit 0
fi
BATCHES=${BATCHES:-3}
BATCHES100=${BATCHES100:-2}
WORK=$(mktemp -d "${TMPDIR:-/tmp}/triad-screening-XXXXXX")
PID=
trap '[ -z "$PID" ] || kill $PID 2>/dev/null || true; [ -n "${KEEP:-}" ] || rm -rf "$WORK"' EXIT
export TRIAD_BENCH_TOKEN=screening-bench-token-0123456789
# A private copy, so that a rebuild during the run does not pull it away.
cp "$BIN" "$WORK/triad"
BIN=$WORK/triad

# The truths and their noise levels.
ls "$DATA/havran_ennis" | sed -n 's/\.png$//p' | sort > "$WORK/names100.txt"
"$BIN" fit --format merl --names "$WORK/names100.txt" --dims 5 --out "$WORK/merl100_d5" \
  "$DATA/answers_train.json" > "$WORK/fit.out" 2>&1
node -e '
const fs = require("fs");
const rows = fs.readFileSync(process.argv[1], "utf8").trim().split("\n");
const out = [rows[0]];
for (let k = 0; k < 39; k++) {
  const r = rows[1 + Math.round(k * 100 / 39)].split(",");
  r[1] = String(k);
  out.push(r.join(","));
}
fs.writeFileSync(process.argv[2], out.join("\n") + "\n");
' "$WORK/merl100_d5.csv" "$WORK/merl39_d5.csv"
node -e '
// The noise at which a Thurstonian observer (|x_p - x_q| + noise N(0,1) per
// pair, the smallest wins) picks the truth closest pair on the given share
// of random triplets: bisection on a fixed set of 40k triplets and normals.
const fs = require("fs");
function rng(seed) { let a = seed >>> 0; return () => { a = (a + 0x6d2b79f5) >>> 0; let t = a;
  t = Math.imul(t ^ (t >>> 15), t | 1); t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
  return ((t ^ (t >>> 14)) >>> 0) / 4294967296; }; }
for (const file of process.argv.slice(1)) {
  const X = fs.readFileSync(file, "utf8").trim().split("\n").slice(1).map((l) => l.split(",").slice(2).map(Number));
  const r = rng(7), n = X.length, T = 40000;
  const gauss = () => Math.sqrt(-2 * Math.log(1 - r())) * Math.cos(2 * Math.PI * r());
  const d = (i, j) => Math.hypot(...X[i].map((v, k) => v - X[j][k]));
  const trips = [];
  for (let t = 0; t < T; t++) {
    let a, b, c; do { a = r() * n | 0; b = r() * n | 0; c = r() * n | 0; } while (a === b || b === c || a === c);
    const D = [d(a, b), d(a, c), d(b, c)];
    trips.push([D, D.indexOf(Math.min(...D)), gauss(), gauss(), gauss()]);
  }
  const agree = (s) => trips.filter(([D, best, e0, e1, e2]) => {
    const P = [D[0] + s * e0, D[1] + s * e1, D[2] + s * e2];
    return P.indexOf(Math.min(...P)) === best; }).length / T;
  for (const target of [0.95, 0.875, 0.75]) {
    let lo = 0, hi = 2;
    for (let it = 0; it < 40; it++) { const m = (lo + hi) / 2; if (agree(m) > target) lo = m; else hi = m; }
    console.log(`${file.replace(/.*\//, "")} ${target} ${((lo + hi) / 2).toFixed(4)}`);
  }
}' "$WORK/merl39_d5.csv" "$WORK/merl100_d5.csv" > "$WORK/noise.txt"
echo "truths: $(head -c 300 "$WORK/fit.out" | tr '\n' ' '); noise: $(tr '\n' ';' < "$WORK/noise.txt")"

# One cell: prints one line per worker type and one summary line.
cell() {
  n=$1 selector=$2 agreement=$3 seed=$4 rule=$5 mix=${6:-crowd}
  types=diligent:0.9,random:0.05,inconsistent:0.05
  [ "$mix" != imagebots ] || types=diligent:0.8,random:0.05,inconsistent:0.05,imagebot:0.1
  truth=$WORK/merl${n}_d5.csv
  noise=$(awk -v f="merl${n}_d5.csv" -v a="$agreement" '$1 == f && $2 + 0 == a + 0 { print $3 }' "$WORK/noise.txt")
  batches=$BATCHES
  [ "$n" -lt 100 ] || batches=$BATCHES100
  dir=$WORK/$n-$selector-$agreement-$seed-$rule-$mix
  mkdir -p "$dir"
  node -e '
const fs = require("fs");
const [truth, data, selector, rule, batches, seed, out] = process.argv.slice(1);
const ids = fs.readFileSync(truth, "utf8").trim().split("\n").slice(1).map((l) => l.split(",")[0]);
const stimuli = ids.map((id) => ({ id, image: `${id}.png` }));
// Obvious training: the same material twice against another one.
const training = ids.slice(0, 10).map((id, i) => ({ stimuli: [id, id, ids[(i + 13) % ids.length]], pair: [0, 1] }));
fs.writeFileSync(out, JSON.stringify({
  name: "screening-bench", listen: { address: "127.0.0.1", port: 0 }, database: "exp.db",
  admin_token_env: "TRIAD_BENCH_TOKEN", static_dir: process.env.ROOT + "/static",
  stimuli_dir: `${data}/havran_ennis`, stimuli, training,
  protocol: { delay_ms: 1, training_trials: 10, training_max_errors: 2, test_trials: 100,
              validation_trials: 10, validation_min_consistency: 0.8, screening: rule },
  sampling: { selector, batch_size: 400, responses_per_triplet: 5, max_iterations: Number(batches),
              min_mean_info_gain: 0, lambda: 26, seed: 2021 + Number(seed) } }, null, 1));
' "$truth" "$DATA" "$selector" "$rule" "$batches" "$seed" "$dir/config.json"
  "$BIN" serve "$dir/config.json" > "$dir/serve.out" 2> "$dir/serve.err" &
  PID=$!
  url=
  for _ in $(seq 1 1200); do # up to 5 min: a loaded machine encodes the image variants slowly
    url=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$dir/serve.out")
    [ -n "$url" ] && break
    sleep 0.25
  done
  [ -n "$url" ] || { echo "screening.sh: the server did not start:" >&2; cat "$dir/serve.err" >&2; exit 1; }
  t0=$(date +%s)
  bots=
  if [ "$mix" = bots ]; then # 8 each of the bots, alongside the crowd, once batch 2 is out
    for b in imagebot memoriser inconsistent biased; do
      (until [ "$(curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$url/api/v1/admin/batches" |
                 node -e 'let s = ""; process.stdin.on("data", (d) => s += d).on("end", () =>
                   console.log(JSON.parse(s || "{}").batches?.length ?? 0))')" -ge 2 ]; do sleep 0.2; done
       "$BIN" simulate "$url" --admin-token-env TRIAD_BENCH_TOKEN --workers 8 --concurrency 2 \
        --truth "$truth" --noise "$noise" --seed "$seed" --quiet --prefix "$b-" --type "$b" \
        --sessions "$dir/sessions-$b.tsv" > "$dir/sim-$b.json" 2>&1 || true) &
      bots="$bots $!"
    done
  fi
  "$BIN" simulate "$url" --admin-token-env TRIAD_BENCH_TOKEN --workers 20000 --concurrency 6 \
    --truth "$truth" --noise "$noise" --seed "$seed" --quiet --prefix "S$seed-" \
    --type "$types" --sessions "$dir/sessions.tsv" > "$dir/sim.json" 2> "$dir/sim.err" || true
  for b in $bots; do wait "$b" || true; done
  cat "$dir"/sessions-*.tsv >> "$dir/sessions.tsv" 2>/dev/null || true
  curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$url/api/v1/admin/participants" > "$dir/participants.json"
  curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$url/api/v1/admin/export/responses.csv?rejected=1" > "$dir/responses.csv"
  kill $PID 2>/dev/null || true
  wait $PID 2>/dev/null || true
  PID=
  node "$ROOT/tests/bench/screening_report.mjs" "$dir" "$n:$selector:$agreement:$seed:$rule:$mix" $(( $(date +%s) - t0 ))
}

export ROOT
if [ $# -eq 0 ]; then
  set --
  for n in 39 100; do
    for sel in random adaptive; do
      for a in 0.95 0.875 0.75; do
        for seed in 1 2; do set -- "$@" "$n:$sel:$a:$seed:fair"; done
      done
    done
  done
  set -- "$@" 39:random:0.875:1:paper 39:random:0.875:2:paper 100:random:0.875:1:paper 100:random:0.875:2:paper \
    39:random:0.875:1:fair:bots 39:adaptive:0.875:1:fair:bots
fi
echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"
for c in "$@"; do
  IFS=: read -r n sel a seed rule mix <<EOC
$c
EOC
  cell "$n" "$sel" "$a" "$seed" "$rule" "$mix"
done
