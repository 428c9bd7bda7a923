#!/usr/bin/env bash
# Offline detection and repair by the GCAN alone (no duplicate copies), per robot, element and
# corruption protocol: random corruption at rate 0.3, scale 1.0, seed 0; `rcfd train --steps 10`
# trains the GCAN (gcan_steps), repairs the log and reports (the policy's 10 steps touch neither).
#   bash bench/detection.sh [ROBOTS] [CASES]
#   defaults: "hopper walker2d halfcheetah" "riql:obs sensor:obs riql:act riql:rew"
# Results: runs/detection/results.jsonl (one JSON line per case) and runs/detection/summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOTS=${1:-"hopper walker2d halfcheetah"}
CASES=${2:-"riql:obs sensor:obs riql:act riql:rew"}
RCFD=${RCFD:-devel/lib/rcfd_ros/rcfd}
OUT=runs/detection
mkdir -p "$OUT"
touch "$OUT/results.jsonl"
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive
for robot in $ROBOTS; do
  for c in $CASES; do
    proto=${c%%:*} el=${c#*:}
    name="$robot-$proto-$el"
    grep -q "\"name\":\"$name\"" "$OUT/results.jsonl" && continue
    bag="$OUT/$name.bag"
    [ -f "$bag" ] || "$RCFD" corrupt --in "bags/$robot-medium-replay.bag" --out "$bag" --element "$el" --mode random \
      --rate 0.3 --scale 1.0 --seed 0 --protocol "$proto" --json > /dev/null
    line=$("$RCFD" train --algo rcfd --bag "$bag" --config "config/$robot.yaml" --steps 10 --seed 0 --eval-every 0 \
      --eval-episodes 1 --out "$OUT/$name.rcfd" --run-dir "$OUT/$name" --json 2> "$OUT/$name.err" | tail -n 1) || true
    [ "${line:0:1}" = "{" ] || { echo "case $name failed: see $OUT/$name.err" >&2; continue; }
    printf '{"name":"%s","robot":"%s","protocol":"%s","element":"%s","cpu":"%s",%s\n' "$name" "$robot" "$proto" "$el" \
      "$(lscpu | sed -n 's/^Model name: *//p' | head -n 1)" "${line#\{}" >> "$OUT/results.jsonl"
  done
done
/usr/bin/python3 - "$OUT/results.jsonl" <<'PY' | tee "$OUT/summary.md"
import json, sys
names = {"obs": "observation", "act": "action", "rew": "reward"}
print("| robot | protocol | element | precision | recall | F1 | repair RMSE before → after |")
print("|---|---|---|---|---|---|---|")
for line in open(sys.argv[1]):
    if not line.strip():
        continue
    r = json.loads(line)
    e = next(x for x in r["repair"] if x["element"] == names[r["element"]])
    print(f"| {r['robot']} | {r['protocol']} | {r['element']} | {e['precision']:.3f} | {e['recall']:.3f} | "
          f"**{e['f1']:.3f}** | {e['repair_rmse_before']:.3f} → {e['repair_rmse_after']:.3f} |")
PY
