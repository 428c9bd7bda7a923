#!/usr/bin/env bash
# Trains baselines on the shipped logs and summarises the final D4RL-normalised scores.
#   bash bench/baselines.sh [STEPS] [SEEDS] [ALGOS] [ROBOTS]
#   defaults: 20000 "0 1 2" "bc iql riql" "hopper walker2d halfcheetah"
# Each run: rcfd train --algo A --bag bags/<robot>-medium-replay.bag --config config/<robot>.yaml
#   --steps STEPS --seed S --eval-every STEPS/4 --eval-episodes 10; one Eigen thread per run.
# Results: $OUT/<algo>_<robot>_s<seed>/ (log.csv, config), $OUT/results.jsonl, and a table printed
# at the end (also $OUT/summary.md); OUT defaults to runs/bench.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${1:-20000}
SEEDS=${2:-"0 1 2"}
ALGOS=${3:-"bc iql riql"}
ROBOTS=${4:-"hopper walker2d halfcheetah"}
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=${OUT:-runs/bench}
mkdir -p "$OUT"
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive
for robot in $ROBOTS; do
  for algo in $ALGOS; do
    for seed in $SEEDS; do
      name=${algo}_${robot}_s${seed}
      "$RCFD" train --algo "$algo" --bag "bags/$robot-medium-replay.bag" --config "config/$robot.yaml" \
        --steps "$STEPS" --seed "$seed" --eval-every $((STEPS / 4)) --eval-episodes 10 \
        --out "$OUT/$name.rcfd" --run-dir "$OUT/$name" --json 2> "$OUT/$name.err" | tail -n 1 |
        sed "s/^{/{\"robot\":\"$robot\",/" >> "$OUT/results.jsonl"
    done
  done
done
/usr/bin/python3 bench/summarize.py "$OUT/results.jsonl" | tee "$OUT/summary.md"
