#!/usr/bin/env bash
# Regenerates the paper-size logs bags/<robot>-replay-paper.bag: online SAC on each robot for
# exactly the number of transitions of the paper's Table A1 (D4RL medium-replay-v2 as the paper
# counts it: hopper 200,920, halfcheetah 101,000, walker2d 100,930), every transition it saw kept
# in order (no subsampling), then their checksums in bags/SHA256SUMS.
#   bash scripts/make_paper_bags.sh [OUT_DIR]    (default bags/; the SAC policies land beside the logs)
# walker2d is the exception: at 100,930 steps its SAC evaluates at about 290 (normalised 6), far
# below a medium policy, also with two gradient steps per environment step, so its log runs until
# the medium target of the shipped logs, evaluation return 1500 (bags/README.md); with seed 2 it
# got there at 200,000 steps (seeds 0 and 1 had not by 178,000 and 100,930). Two logs at a time,
# one core each: hopper on one core, walker2d then halfcheetah on the other.
# Progress logs: runs/paper-bags/<robot>.log.
set -euo pipefail
cd "$(dirname "$0")/.."
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=${1:-bags}
mkdir -p "$OUT" runs/paper-bags
# every path as the repository sees it: the commands are recorded in each bag's DatasetInfo.producer
OUT=$(realpath --relative-to=. "$OUT")
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive
collect() {  # env seed [options of rcfd collect]
  local env=$1 seed=$2
  shift 2
  "$RCFD" collect --env "$env" "$@" --seed "$seed" --compression bz2 \
    --out "$OUT/$env-replay-paper.bag" --policy-out "$OUT/$env-replay-paper.sac.rcfd" --json
}
collect hopper 0 --max-steps 200920 > runs/paper-bags/hopper.log 2>&1 &
{ collect walker2d 2 --until-return 1500 --max-steps 400000 > runs/paper-bags/walker2d.log 2>&1
  collect halfcheetah 0 --max-steps 101000 > runs/paper-bags/halfcheetah.log 2>&1; } &
wait
tail -n 1 runs/paper-bags/*.log
(cd "$OUT" && sha256sum ./*.bag | sed 's| \./| |' > SHA256SUMS.tmp && mv SHA256SUMS.tmp SHA256SUMS)
