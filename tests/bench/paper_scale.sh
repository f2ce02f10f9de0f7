#!/bin/sh
# paper_scale.sh [selector] [workers] [noise]: a whole paper-scale experiment end to
# end (39 stimuli, 15 batches x 400 triplets x 5 accepted responses, 100 test
# + 10 validation + 10 training trials per HIT), played by `triad simulate`
# against `triad serve` with a 1 ms delay.  Prints the simulator's summary,
# the wall time, and per batch the turnaround (next batch created - this one
# completed) and the adaptive step's own durations.  A benchmark: it prints
# figures, nothing is pass/fail.  Needs node (for the JSON) and build/triad.
set -eu
SELECTOR=${1:-adaptive}
WORKERS=${2:-360}
NOISE=${3:-0.1}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=${TRIAD_BIN:-$ROOT/build/triad}
DIR=$(mktemp -d /tmp/triad-paper-XXXXXX)
trap 'kill $PID 2>/dev/null || true; rm -rf "$DIR"' EXIT
mkdir -p "$DIR/static/img"
# A 1x1 gray PNG for every stimulus (the simulator never looks at pixels).
png='\211PNG\r\n\032\n\000\000\000\rIHDR\000\000\000\001\000\000\000\001\010\000\000\000\000:~\233U\000\000\000\nIDATx\234c`\000\000\000\002\000\001H\257\244q\000\000\000\000IEND\256B`\202'
stim="" train=""
i=0
while [ $i -lt 39 ]; do
  printf "$png" > "$DIR/static/img/m$i.png"
  stim="$stim${stim:+,}{\"id\":\"m$i\",\"image\":\"img/m$i.png\"}"
  [ $i -lt 10 ] && train="$train${train:+,}{\"stimuli\":[\"m$i\",\"m$i\",\"m$(( (i + 13) % 39 ))\"],\"pair\":[0,1]}"
  i=$((i + 1))
done
cat > "$DIR/config.json" <<JSON
{"name":"paper-scale","listen":{"address":"127.0.0.1","port":0},"database":"exp.db",
 "admin_token_env":"TRIAD_BENCH_TOKEN","static_dir":"$ROOT/static","stimuli_dir":"static","stimuli":[$stim],"training":[$train],
 "protocol":{"delay_ms":1,"training_trials":10,"training_max_errors":2,"test_trials":100,"image_variants":0,
             "validation_trials":10,"validation_min_consistency":0.8},
 "sampling":{"selector":"$SELECTOR","batch_size":400,"responses_per_triplet":5,"max_iterations":15,
             "min_mean_info_gain":1e-6,"lambda":26,"seed":2021}}
JSON
export TRIAD_BENCH_TOKEN=paper-scale-bench-token-0123456789
"$BIN" serve "$DIR/config.json" > "$DIR/serve.out" 2> "$DIR/serve.err" &
PID=$!
for _ in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20; do
  URL=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$DIR/serve.out")
  [ -n "$URL" ] && break
  sleep 0.25
done
echo "server $URL, selector $SELECTOR, $WORKERS workers (load: $(cut -d' ' -f1-3 /proc/loadavg))"
T0=$(date +%s.%N)
"$BIN" simulate "$URL" --workers "$WORKERS" --concurrency 8 --noise "$NOISE" --seed 7 --quiet \
  --admin-token-env TRIAD_BENCH_TOKEN \
  --type diligent:0.9,random:0.04,biased:0.03,inconsistent:0.03
T1=$(date +%s.%N)
# Wait for the last step (final embedding) and print the per-batch figures.
for _ in $(seq 1 120); do
  curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$URL/api/v1/admin/status" | grep -q '"converged"' && break
  sleep 0.5
done
curl -s -H "Authorization: Bearer $TRIAD_BENCH_TOKEN" "$URL/api/v1/admin/batches" > "$DIR/batches.json"
node -e '
const b = JSON.parse(require("fs").readFileSync(process.argv[1])).batches;
const t0 = process.argv[2], t1 = process.argv[3];
console.log(`simulated experiment: ${(t1 - t0).toFixed(1)} s wall, ${b.length} batches`);
for (let i = 0; i < b.length; i++) {
  const m = b[i].metrics || {}, d = m.durations_ms || {};
  const prev = i > 0 ? Date.parse(b[i].created_at) - Date.parse(b[i - 1].completed_at) : NaN;
  console.log(`batch ${String(b[i].index).padStart(2)}  ${b[i].selector.padEnd(8)} turnaround ${isNaN(prev) ? "   -  " : String(prev).padStart(5) + " ms"}` +
    (m.mean_info_gain !== undefined ? `  mean IG ${m.mean_info_gain.toExponential(2)}  fit ${d.fit.toFixed(0)} ms  posterior ${d.posterior.toFixed(0)} ms  score ${d.score.toFixed(1)} ms  step ${d.total.toFixed(0)} ms  dims ${m.dims}  noise ${m.noise.toFixed(3)}` : ""));
}' "$DIR/batches.json" "$T0" "$T1"
grep -E "final embedding|converged|finished" "$DIR/serve.err" | tail -3
