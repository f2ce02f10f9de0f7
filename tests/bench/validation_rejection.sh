#!/bin/sh
# validation_rejection.sh [selector] [batches] [noise] [seed]: how often each
# simulated worker type is rejected, through the real server (paper §4, validation trials).
# 39 stimuli, batches of 400 triplets x 5 accepted responses, HITs of 10
# training + 100 test + 10 validation trials (validation_min_consistency
# 0.8), 1 ms delay; `triad simulate` plays 90% diligent workers (Thurstonian
# observers on a 4-D truth, --noise on the distances), 5% random and 5%
# inconsistent, until `batches` batches are complete.  Prints per type the
# sessions, the accepted ones and the rejection rate.  A benchmark: it
# prints figures, nothing is pass/fail.  Needs node and build/triad.
# Env knobs: TYPES, the simulated mix (default above; the simulator also has
# `biased`, image positions (0,1) 80% of the time); TRAINING, the training
# trials (default 10; 0 leaves validation alone to reject scripts, which
# training otherwise catches first); TRIAD_BIN; KEEP=1 keeps the folder.
set -eu
SELECTOR=${1:-adaptive}
BATCHES=${2:-8}
NOISE=${3:-0.1}
SEED=${4:-7}
TYPES=${TYPES:-diligent:0.9,random:0.05,inconsistent:0.05}
TRAINING=${TRAINING:-10}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=${TRIAD_BIN:-$ROOT/build/triad}
DIR=$(mktemp -d /tmp/triad-valrej-XXXXXX)
trap 'kill $PID 2>/dev/null || true; [ -n "${KEEP:-}" ] || rm -rf "$DIR"' EXIT
mkdir -p "$DIR/static/img"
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
{"name":"validation-rejection","listen":{"address":"127.0.0.1","port":0},"database":"exp.db",
 "admin_token_env":"TRIAD_BENCH_TOKEN","static_dir":"$ROOT/static","stimuli_dir":"static","stimuli":[$stim],"training":[$train],
 "protocol":{"delay_ms":1,"training_trials":$TRAINING,"training_max_errors":2,"test_trials":100,
             "validation_trials":10,"validation_min_consistency":0.8,"image_variants":0},
 "sampling":{"selector":"$SELECTOR","batch_size":400,"responses_per_triplet":5,"max_iterations":$BATCHES,
             "min_mean_info_gain":0,"lambda":26,"seed":2021}}
JSON
export TRIAD_BENCH_TOKEN=validation-bench-token-0123456789
"$BIN" serve "$DIR/config.json" > "$DIR/serve.out" 2> "$DIR/serve.err" &
PID=$!
for _ in $(seq 1 120); do
  URL=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$DIR/serve.out")
  [ -n "$URL" ] && break
  sleep 0.25
done
[ -n "$URL" ] || { echo "validation_rejection.sh: the server did not start:" >&2; cat "$DIR/serve.err" >&2; exit 1; }
echo "server $URL, selector $SELECTOR, $BATCHES batches, noise $NOISE, seed $SEED, $TRAINING training trials (load: $(cut -d' ' -f1-3 /proc/loadavg))"
"$BIN" simulate "$URL" --admin-token-env TRIAD_BENCH_TOKEN --workers 5000 --concurrency 8 --noise "$NOISE" --seed "$SEED" --quiet \
  --prefix W --type "$TYPES" > "$DIR/sim.json" || true
node -e '
const fs = require("fs");
const sim = JSON.parse(fs.readFileSync(process.argv[1]));
for (const [t, v] of Object.entries(sim.types))
  console.log(`${t.padEnd(13)} sessions ${String(v.sessions).padStart(5)}  accepted ${String(v.accepted).padStart(5)}  rejected ${(100 * (1 - v.accepted / v.sessions)).toFixed(1).padStart(5)}%`);
console.log(`outcomes ${JSON.stringify(sim.outcomes)}, answers ${sim.answers}, errors ${sim.errors}`);
' "$DIR/sim.json"
