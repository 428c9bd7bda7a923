#!/usr/bin/env bash
# Runtime detection of an RCFD bundle under the paper's random observation attack (rate 0.3),
# measured the two ways a user serves it, with the same model and rule:
#   in-process: rcfd eval --obs-noise 0.3, repair on and off (per-message precision / recall);
#   through ROS: launch/demo.launch (sim_node -> fault_injector_node -> policy_node, scored by
#   episode_monitor against the injector's rcfd/faults), repair on and off (per channel and per
#   message).
# Usage: scripts/runtime_detection.sh RCFD_BINARY MODEL ROBOT OUT_DIR [EPISODES] [SEED]
# Writes OUT_DIR/{inproc_repair_on,inproc_repair_off,ros_repair_true,ros_repair_false}.json and
# OUT_DIR/runtime_detection.md (a Markdown table of the four).
set -euo pipefail
[ $# -ge 4 ] || { echo "usage: $0 RCFD_BINARY MODEL ROBOT OUT_DIR [EPISODES] [SEED]" >&2; exit 2; }
RCFD="$(readlink -f "$1")"
MODEL="$(readlink -f "$2")"
ROBOT="$3"
OUT="$4"
EPISODES="${5:-10}"
SEED="${6:-42}"
cd "$(dirname "$0")/.."
[ -x "$RCFD" ] || { echo "$0: $1 is not an executable rcfd binary" >&2; exit 2; }
[ -f "$MODEL" ] || { echo "$0: model bundle $2 not found" >&2; exit 2; }
mkdir -p "$OUT"
OUT="$(readlink -f "$OUT")"
"$RCFD" eval --env "$ROBOT" --model "$MODEL" --episodes "$EPISODES" --seed "$SEED" --obs-noise 0.3 --json |
  tail -n 1 > "$OUT/inproc_repair_on.json"
"$RCFD" eval --env "$ROBOT" --model "$MODEL" --episodes "$EPISODES" --seed "$SEED" --obs-noise 0.3 --no-repair --json |
  tail -n 1 > "$OUT/inproc_repair_off.json"
set +u  # ROS's setup scripts read unset variables
# shellcheck disable=SC1091
source "$(dirname "$(dirname "$(dirname "$RCFD")")")/setup.bash"
set -u
PORT=$((11400 + $$ % 500))
export ROS_MASTER_URI=http://localhost:$PORT
for repair in true false; do
  rm -f "$OUT/ros_repair_$repair.json"
  timeout 600 roslaunch -p "$PORT" launch/demo.launch model:="$MODEL" robot:="$ROBOT" episodes:="$EPISODES" \
    seed:="$SEED" repair:=$repair output:="$OUT/ros_repair_$repair.json" > "$OUT/ros_repair_$repair.log" 2>&1 || true
  [ -s "$OUT/ros_repair_$repair.json" ] || { echo "demo.launch (repair $repair) wrote no summary; log: $OUT/ros_repair_$repair.log" >&2; exit 1; }
done
/usr/bin/python3 - "$OUT" "$ROBOT" "$MODEL" "$EPISODES" "$SEED" <<'PY' | tee "$OUT/runtime_detection.md"
import json, sys
out, robot, model, episodes, seed = sys.argv[1:6]
j = lambda n: json.load(open(f"{out}/{n}.json"))
print(f"{robot}, {model}: random observation attack at rate 0.3, {episodes} episodes, seed {seed}\n")
print("| where | repair | normalised score | per channel P / R / F1 | per message P / R |")
print("|---|---|---|---|---|")
for name, key in (("in-process", "inproc_repair_on"), ("in-process", "inproc_repair_off")):
    e = j(key)
    d = e.get("detection")
    det = f"{d['precision']:.3f} / {d['recall']:.3f}" if d else "–"
    rep = "off" if key.endswith("off") else "on"
    print(f"| {name} | {rep} | {e['mean_normalized_score']:.1f} ± {e['std_normalized_score']:.1f} | – | {det} |")
for repair in ("true", "false"):
    r = j(f"ros_repair_{repair}")
    c, m = r["detection"]["channel"], r["detection"]["message"]
    print(f"| through ROS | {'on' if repair == 'true' else 'off'} | {r['mean_normalized_score']:.1f} ± {r['std_normalized_score']:.1f} | "
          f"{c['precision']:.3f} / {c['recall']:.3f} / {c['f1']:.3f} | {m['precision']:.3f} / {m['recall']:.3f} |")
PY
