#!/usr/bin/env bash
# Clean vs corrupted training: for each element, corrupt the shipped log (rate 0.3, scale 1.0),
# train each algorithm on it, and summarise next to the clean runs of bench/baselines.sh.
#   bash bench/corruption.sh [ROBOT] [MODE] [ELEMENTS] [ALGOS] [SEEDS] [STEPS] [JOBS]
#   defaults: hopper random "obs act rew dyn" "iql riql" "0" 20000 2
# Adversarial mode trains (once) and caches an EDAC attacker next to the corrupted bags.
# Results: runs/corruption/results.jsonl and runs/corruption/summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOT=${1:-hopper}
MODE=${2:-random}
ELEMENTS=${3:-"obs act rew dyn"}
ALGOS=${4:-"iql riql"}
SEEDS=${5:-0}
STEPS=${6:-20000}
JOBS=${7:-2}
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=runs/corruption
mkdir -p "$OUT"
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive RCFD OUT ROBOT MODE STEPS
for el in $ELEMENTS; do
  bag="$OUT/$ROBOT-$MODE-$el.bag"
  [ -f "$bag" ] || "$RCFD" corrupt --in "bags/$ROBOT-medium-replay.bag" --out "$bag" --element "$el" --mode "$MODE" \
    --rate 0.3 --scale 1.0 --seed 0 --attacker "$OUT/$ROBOT.edac.rcfd" --config "config/$ROBOT.yaml" --json | tail -n 1
done
run() {  # element algo seed
  name="$2_${ROBOT}_${MODE}_$1_s$3"
  "$RCFD" train --algo "$2" --bag "$OUT/$ROBOT-$MODE-$1.bag" --config "config/$ROBOT.yaml" --steps "$STEPS" --seed "$3" \
    --eval-every $((STEPS / 4)) --eval-episodes 10 --out "$OUT/$name.rcfd" --run-dir "$OUT/$name" --json 2> "$OUT/$name.err" |
    tail -n 1 | sed "s/^{/{\"robot\":\"$ROBOT\",\"mode\":\"$MODE\",\"element\":\"$1\",/" >> "$OUT/results.jsonl"
}
export -f run
for el in $ELEMENTS; do for a in $ALGOS; do for s in $SEEDS; do echo "$el $a $s"; done; done; done |
  xargs -P "$JOBS" -L 1 bash -c 'run "$0" "$1" "$2"'
/usr/bin/python3 - "$OUT/results.jsonl" <<'PY' | tee "$OUT/summary.md"
import json, statistics, sys
from collections import defaultdict
g = defaultdict(list)
for line in open(sys.argv[1]):
    if line.strip():
        r = json.loads(line)
        g[(r["robot"], r["mode"], r["element"], r["algo"])].append(r["final_normalized"])
print("| robot | mode | element | algo | seeds | normalised score (mean ± std) |")
print("|---|---|---|---|---|---|")
for k, v in sorted(g.items()):
    sd = statistics.pstdev(v) if len(v) > 1 else 0.0
    print(f"| {k[0]} | {k[1]} | {k[2]} | {k[3]} | {len(v)} | {statistics.mean(v):.1f} ± {sd:.1f} |")
PY
