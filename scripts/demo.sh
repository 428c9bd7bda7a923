#!/usr/bin/env bash
# `make demo`: the main job on the shipped data, end to end, in a few minutes on 2 cores:
# validate the shipped hopper log, train IQL on it, evaluate the saved model in MuJoCo.
# (It grows into the RCFD pipeline as the corruption, RCFD and node issues land.)
set -euo pipefail
RCFD="$1"
cd "$(dirname "$0")/.."
ROBOT=${ROBOT:-hopper}
STEPS=${STEPS:-20000}
BAG=bags/$ROBOT-medium-replay.bag
mkdir -p runs/demo
echo "== 1. the shipped log =="
"$RCFD" inspect "$BAG" | head -n 6
echo "== 2. IQL, $STEPS steps =="
"$RCFD" train --algo iql --bag "$BAG" --config "config/$ROBOT.yaml" --steps "$STEPS" --seed 0 \
  --eval-every $((STEPS / 4)) --eval-episodes 10 --out runs/demo/iql_$ROBOT.rcfd --run-dir runs/demo/iql_$ROBOT
echo "== 3. the saved model in MuJoCo =="
"$RCFD" eval --env "$ROBOT" --model runs/demo/iql_$ROBOT.rcfd --episodes 10 --seed 42
echo "run folder: runs/demo/iql_$ROBOT (log.csv, config.yaml, checkpoint.rcfd)"
