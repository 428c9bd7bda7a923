#!/usr/bin/env bash
# The paper's Figure 5: each of lambda_cause, lambda_contrastive and lambda_consistency swept over
# VALUES with the other two at Table A2's defaults (0.5, 0.5, 0.7), RCFD in the joint schedule
# (rcfd.schedule: joint, where l_consistency weighs the GCAN against the rest of J), on one
# corrupted log; the default point also in the staged schedule for comparison.
#   bash bench/lambda_sweep.sh [ROBOT] [ELEMENT] [SEEDS] [STEPS] [JOBS] [VALUES]
#   defaults: hopper obs "0" 10000 1 "0 0.3 0.5 0.7 1.0"
# Runs already in runs/lambda_sweep/results.jsonl are skipped, so the grid grows across calls.
# Needs the corrupted bag of bench/corruption.sh (made here if missing). Results:
# runs/lambda_sweep/results.jsonl (one JSON line per run: the lambdas, the schedule, the score and
# the last repair's report) and runs/lambda_sweep/summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOT=${1:-hopper}
EL=${2:-obs}
SEEDS=${3:-0}
STEPS=${4:-10000}
JOBS=${5:-1}
VALUES=${6:-"0 0.3 0.5 0.7 1.0"}
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=runs/lambda_sweep
mkdir -p "$OUT" runs/corruption
touch "$OUT/results.jsonl"
BAG=runs/corruption/$ROBOT-random-$EL.bag
[ -f "$BAG" ] || "$RCFD" corrupt --in "bags/$ROBOT-medium-replay.bag" --out "$BAG" --element "$EL" --mode random \
  --rate 0.3 --scale 1.0 --seed 0 --json | tail -n 1
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive RCFD OUT ROBOT EL STEPS BAG
run() {  # schedule cause contrastive consistency seed
  name="rcfd_${1}_c$2_k$3_g$4_${ROBOT}_${EL}_s$5_n$STEPS"
  grep -q "\"name\":\"$name\"" "$OUT/results.jsonl" && return 0
  cfg="$OUT/$name.yaml"
  { echo "defaults: $PWD/config/defaults.yaml"; grep -v '^defaults:' "config/$ROBOT.yaml"
    printf 'rcfd:\n  schedule: %s\n  lambda_cause: %s\n  lambda_contrastive: %s\n  lambda_consistency: %s\n' \
      "$1" "$2" "$3" "$4"; } > "$cfg"
  line=$("$RCFD" train --algo rcfd --bag "$BAG" --config "$cfg" --steps "$STEPS" --seed "$5" --eval-every 0 \
    --eval-episodes 10 --out "$OUT/$name.rcfd" --run-dir "$OUT/$name" --json 2> "$OUT/$name.err" | tail -n 1) || true
  # a failed or interrupted run records nothing (its .err says why); the next call runs it again
  [ "${line:0:1}" = "{" ] || { echo "run $name failed: see $OUT/$name.err" >&2; return 0; }
  printf '{"name":"%s","robot":"%s","element":"%s","schedule":"%s","lambda_cause":%s,"lambda_contrastive":%s,"lambda_consistency":%s,"cpu":"%s",%s\n' \
    "$name" "$ROBOT" "$EL" "$1" "$2" "$3" "$4" "$(lscpu | sed -n 's/^Model name: *//p' | head -n 1)" "${line#\{}" \
    >> "$OUT/results.jsonl"
}
export -f run
{
  for s in $SEEDS; do
    echo "joint 0.5 0.5 0.7 $s"
    echo "staged 0.5 0.5 0.7 $s"
    for v in $VALUES; do
      [ "$v" = 0.5 ] || echo "joint $v 0.5 0.7 $s"
      [ "$v" = 0.5 ] || echo "joint 0.5 $v 0.7 $s"
      [ "$v" = 0.7 ] || echo "joint 0.5 0.5 $v $s"
    done
  done
} | xargs -P "$JOBS" -L 1 bash -c 'run "$0" "$1" "$2" "$3" "$4"'
/usr/bin/python3 bench/summarize_sweep.py "$OUT/results.jsonl" | tee "$OUT/summary.md"
