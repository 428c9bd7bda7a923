#!/usr/bin/env bash
# RCFD ablations (the paper's Figure 3): without disentanglement, without perturbation, without
# GCAN, next to full RCFD, on one corrupted log.
#   bash bench/ablation.sh [ROBOT] [ELEMENT] [SEEDS] [STEPS] [JOBS] [VARIANTS]
#   defaults: hopper obs "0" 20000 2 "full no_disentangle no_perturbation no_gcan"
# ("full" is the same run as bench/corruption.sh's rcfd run for that element and seed)
# Needs the corrupted bag of bench/corruption.sh (runs/corruption/<robot>-random-<element>.bag;
# made here if missing). Results: runs/ablation/results.jsonl and runs/ablation/summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOT=${1:-hopper}
EL=${2:-obs}
SEEDS=${3:-0}
STEPS=${4:-20000}
JOBS=${5:-2}
VARIANTS=${6:-"full no_disentangle no_perturbation no_gcan"}
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=runs/ablation
mkdir -p "$OUT" runs/corruption
BAG=runs/corruption/$ROBOT-random-$EL.bag
[ -f "$BAG" ] || "$RCFD" corrupt --in "bags/$ROBOT-medium-replay.bag" --out "$BAG" --element "$EL" --mode random \
  --rate 0.3 --scale 1.0 --seed 0 --json | tail -n 1
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive RCFD OUT ROBOT EL STEPS BAG
run() {  # variant seed
  cfg="$OUT/$ROBOT-$1.yaml"
  # the robot's configuration with the variant's switch overridden (config/defaults.yaml holds the rest)
  { echo "defaults: $PWD/config/defaults.yaml"; grep -v '^defaults:' "config/$ROBOT.yaml"
    case "$1" in
      no_disentangle) printf 'rcfd:\n  disentangle: false\n' ;;
      no_perturbation) printf 'rcfd:\n  perturbation: false\n' ;;
      no_gcan) printf 'rcfd:\n  gcan: false\n' ;;
    esac; } > "$cfg"
  name="rcfd_${1}_${ROBOT}_${EL}_s$2"
  "$RCFD" train --algo rcfd --bag "$BAG" --config "$cfg" --steps "$STEPS" --seed "$2" --eval-every $((STEPS / 4)) \
    --eval-episodes 10 --out "$OUT/$name.rcfd" --run-dir "$OUT/$name" --json 2> "$OUT/$name.err" |
    tail -n 1 | sed "s/^{/{\"robot\":\"$ROBOT\",\"element\":\"$EL\",\"variant\":\"$1\",/" >> "$OUT/results.jsonl"
}
export -f run
for v in $VARIANTS; do for s in $SEEDS; do echo "$v $s"; done; done |
  xargs -P "$JOBS" -L 1 bash -c 'run "$0" "$1"'
/usr/bin/python3 - "$OUT/results.jsonl" <<'PY' | tee "$OUT/summary.md"
import json, statistics, sys
from collections import defaultdict
g = defaultdict(list)
for line in open(sys.argv[1]):
    if line.strip():
        r = json.loads(line)
        g[(r["robot"], r["element"], r["variant"])].append(r["final_normalized"])
print("| robot | element | variant | seeds | normalised score (mean ± std) |")
print("|---|---|---|---|---|")
for k, v in sorted(g.items()):
    sd = statistics.pstdev(v) if len(v) > 1 else 0.0
    print(f"| {k[0]} | {k[1]} | {k[2]} | {len(v)} | {statistics.mean(v):.1f} ± {sd:.1f} |")
PY
