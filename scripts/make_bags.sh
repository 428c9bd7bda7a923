#!/usr/bin/env bash
# Regenerates the shipped medium-replay logs in bags/: SAC on each robot until its deterministic
# evaluation return reaches about a third of D4RL's expert return, every transition recorded, then
# whole episodes subsampled to at most 50k transitions for git.
#   bash scripts/make_bags.sh [OUT_DIR]     (full logs and SAC policies land in OUT_DIR, default bags/full)
# Two robots run at a time, one core each (about an hour on the 2-core build machine).
set -euo pipefail
cd "$(dirname "$0")/.."
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=${1:-bags/full}
mkdir -p "$OUT"
# every path as the repository sees it: the commands are recorded in each bag's DatasetInfo.producer
OUT=$(realpath --relative-to=. "$OUT")
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive
collect() {  # env target max_steps
  "$RCFD" collect --env "$1" --until-return "$2" --max-steps "$3" --seed 0 --out "$OUT/$1-medium-replay.bag" --json
  "$RCFD" subsample "$OUT/$1-medium-replay.bag" --out "bags/$1-medium-replay.bag" --max-transitions 50000 --seed 0 \
    --compression bz2 --json
}
collect hopper 1100 200000 > "$OUT/hopper.log" 2>&1 &
collect halfcheetah 4000 200000 > "$OUT/halfcheetah.log" 2>&1
collect walker2d 1500 250000 > "$OUT/walker2d.log" 2>&1
wait
tail -n 2 "$OUT"/*.log
