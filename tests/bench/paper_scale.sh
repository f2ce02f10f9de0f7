#!/bin/sh
# paper_scale.sh [selector] [workers] [noise]: a whole paper-scale experiment end to
# end (39 stimuli, 15 batches x 400 triplets x 5 accepted responses, 100 test
# + 10 validation + 10 training trials per HIT), played by `triad simulate`
# against `triad serve` with a 1 ms delay.  Prints the simulator's summary,
# the wall time, and per batch the turnaround (next batch created - this one
# completed), whether it was prepared early, and the adaptive step's own
# durations; then the turnaround's median and max, the share of test trials
# served from a batch that was already complete before the next one existed
# (work done late), the answer rate and the load.  A benchmark: it prints figures, nothing is pass/fail.
# Needs node (for the JSON), sqlite3 (for the trials) and build/triad.
# Environment: PAPER_N stimuli (39), PAPER_BATCHES max_iterations (15),
# PAPER_SEED the simulator's and the experiment's seed (7), PAPER_EARLY
# sampling.early_start and PAPER_MARGIN sampling.early_margin (unset: the
# server's defaults), PAPER_CONCURRENCY (8).
set -eu
SELECTOR=${1:-adaptive}
WORKERS=${2:-360}
NOISE=${3:-0.1}
N=${PAPER_N:-39}
BATCHES=${PAPER_BATCHES:-15}
SEED=${PAPER_SEED:-7}
CONC=${PAPER_CONCURRENCY:-8}
EARLY=""
[ -n "${PAPER_EARLY:-}" ] && EARLY="\"early_start\":$PAPER_EARLY,"
[ -n "${PAPER_MARGIN:-}" ] && EARLY="$EARLY\"early_margin\":$PAPER_MARGIN,"
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=${TRIAD_BIN:-$ROOT/build/triad}
DIR=$(mktemp -d /tmp/triad-paper-XXXXXX)
trap 'kill $PID 2>/dev/null || true; rm -rf "$DIR"' EXIT
mkdir -p "$DIR/static/img"
# A 1x1 gray PNG for every stimulus (the simulator never looks at pixels).
png='\211PNG\r\n\032\n\000\000\000\rIHDR\000\000\000\001\000\000\000\001\010\000\000\000\000:~\233U\000\000\000\nIDATx\234c`\000\000\000\002\000\001H\257\244q\000\000\000\000IEND\256B`\202'
stim="" train=""
i=0
while [ $i -lt "$N" ]; do
  printf "$png" > "$DIR/static/img/m$i.png"
  stim="$stim${stim:+,}{\"id\":\"m$i\",\"image\":\"img/m$i.png\"}"
  [ $i -lt 10 ] && train="$train${train:+,}{\"stimuli\":[\"m$i\",\"m$i\",\"m$(( (i + 13) % N ))\"],\"pair\":[0,1]}"
  i=$((i + 1))
done
cat > "$DIR/config.json" <<JSON
{"name":"paper-scale","listen":{"address":"127.0.0.1","port":0},"database":"exp.db",
 "admin_token_env":"TRIAD_BENCH_TOKEN","static_dir":"$ROOT/static","stimuli_dir":"static","stimuli":[$stim],"training":[$train],
 "protocol":{"delay_ms":1,"training_trials":10,"training_max_errors":2,"test_trials":100,"image_variants":0,
             "validation_trials":10,"validation_min_consistency":0.8},
 "sampling":{"selector":"$SELECTOR","batch_size":400,"responses_per_triplet":5,"max_iterations":$BATCHES,
             $EARLY"min_mean_info_gain":1e-6,"lambda":26,"seed":$((2014 + SEED))}}
JSON
export TRIAD_BENCH_TOKEN=paper-scale-bench-token-0123456789
"$BIN" serve "$DIR/config.json" > "$DIR/serve.out" 2> "$DIR/serve.err" &
PID=$!
for _ in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20; do
  URL=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$DIR/serve.out")
  [ -n "$URL" ] && break
  sleep 0.25
done
echo "server $URL, N $N, selector $SELECTOR, $WORKERS workers, seed $SEED, early_start ${PAPER_EARLY:-default} margin ${PAPER_MARGIN:-default} (load: $(cut -d' ' -f1-3 /proc/loadavg))"
T0=$(date +%s.%N)
"$BIN" simulate "$URL" --workers "$WORKERS" --concurrency "$CONC" --noise "$NOISE" --seed "$SEED" --quiet \
  --admin-token-env TRIAD_BENCH_TOKEN \
  --type diligent:0.9,random:0.04,biased:0.03,inconsistent:0.03
T1=$(date +%s.%N)
# Wait for the last step (final embedding) and print the per-batch figures.
for _ in $(seq 1 120); do
  curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$URL/api/v1/admin/status" | grep -q '"converged"' && break
  sleep 0.5
done
curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$URL/api/v1/admin/batches" > "$DIR/batches.json"
# Test trials served late: from a batch that had completed, before the next
# one existed (the last batch excluded: after it only the final step
# follows).  Anchors (validation's random-batch trials, served from an
# earlier batch on purpose) are not late; counted apart.
LATE=$(sqlite3 "$DIR/exp.db" "SELECT count(*),
  coalesce(sum(t.served_at > b.completed_at AND (n.created_at IS NULL OR t.served_at < n.created_at)), 0),
  coalesce(sum(n.created_at IS NOT NULL AND t.served_at >= n.created_at), 0)
  FROM trials t JOIN batch_triplets bt ON bt.id = t.triplet JOIN batches b ON b.idx = bt.batch
  LEFT JOIN batches n ON n.idx = b.idx + 1
  WHERE t.kind = 'test' AND t.served_at IS NOT NULL AND b.idx < (SELECT max(idx) FROM batches)")
ANSWERS=$(sqlite3 "$DIR/exp.db" "SELECT count(*) FROM trials WHERE answered_at IS NOT NULL")
node -e '
const b = JSON.parse(require("fs").readFileSync(process.argv[1])).batches;
const t0 = process.argv[2], t1 = process.argv[3], late = process.argv[4].split("|").map(Number);
const answers = Number(process.argv[5]);
console.log(`simulated experiment: ${(t1 - t0).toFixed(1)} s wall, ${b.length} batches, ${answers} answers (${(answers / (t1 - t0)).toFixed(0)} answers/s)`);
const turn = [], wall = [], cpu = [];
for (let i = 0; i < b.length; i++) {
  const m = b[i].metrics || {}, d = m.durations_ms || {}, sc = m.schedule || {};
  const prev = i > 0 ? Date.parse(b[i].created_at) - Date.parse(b[i - 1].completed_at) : NaN;
  if (!isNaN(prev)) turn.push(prev);
  if (sc.step_wall_ms !== undefined) { wall.push(sc.step_wall_ms); cpu.push(sc.step_cpu_ms); }
  const early = sc.early ? ` early (${(100 * sc.batch_share).toFixed(0)}% in, ready ${sc.ready_before_complete_ms} ms before)` : "";
  console.log(`batch ${String(b[i].index).padStart(2)}  ${b[i].selector.padEnd(8)} turnaround ${isNaN(prev) ? "   -  " : String(prev).padStart(5) + " ms"}` +
    (m.mean_info_gain !== undefined ? `  mean IG ${m.mean_info_gain.toExponential(2)}  fit ${d.fit.toFixed(0)} ms  posterior ${d.posterior.toFixed(0)} ms  score ${d.score.toFixed(1)} ms  step ${d.total.toFixed(0)} ms` +
      (sc.step_cpu_ms !== undefined ? ` (CPU ${sc.step_cpu_ms.toFixed(0)} ms)` : "") + `  dims ${m.dims}  noise ${m.noise.toFixed(3)}` : "") + early);
}
const med = (v) => { const s = [...v].sort((x, y) => x - y); return s.length ? (s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2) : NaN; };
const mx = (v) => v.length ? Math.max(...v) : NaN;
console.log(`turnaround median ${med(turn).toFixed(0)} ms, max ${mx(turn).toFixed(0)} ms over ${turn.length} batches; ` +
  `step wall median ${med(wall).toFixed(0)} / max ${mx(wall).toFixed(0)} ms, CPU ${med(cpu).toFixed(0)} / ${mx(cpu).toFixed(0)} ms`);
console.log(`test trials served late (from a complete batch before the next existed): ${late[1]} of ${late[0]} (${(100 * late[1] / late[0]).toFixed(1)}%); ` +
  `from an earlier batch on purpose (anchors): ${late[2]} (${(100 * late[2] / late[0]).toFixed(1)}%)`);
' "$DIR/batches.json" "$T0" "$T1" "$LATE" "$ANSWERS"
grep -E "final embedding|converged|finished" "$DIR/serve.err" | tail -3
echo "load at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
