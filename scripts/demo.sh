#!/usr/bin/env bash
# `make demo`: the main job on the shipped data, end to end, in about ten minutes on 2 cores:
# corrupt the shipped hopper log (random observation corruption, rate 0.3, scale 1), train IQL
# and RCFD on it, show what RCFD's diagnoser found in the log, then run both policies in MuJoCo
# with live observation corruption, RCFD with and without repair, first in-process (`rcfd eval`),
# then through ROS (launch/demo.launch: sim_node -> fault_injector_node -> policy_node, scored by
# episode_monitor against the injector's ground truth). Summary: runs/demo/summary.md, plot
# runs/demo/returns.png.
set -euo pipefail
RCFD="$1"
cd "$(dirname "$0")/.."
ROBOT=${ROBOT:-hopper}
STEPS=${STEPS:-10000}
BAG=bags/$ROBOT-medium-replay.bag
OUT=runs/demo
mkdir -p "$OUT"
echo "== 1. the shipped log =="
"$RCFD" inspect "$BAG" | head -n 6
echo "== 2. random observation corruption (rate 0.3, scale 1.0) =="
[ -f "$OUT/$ROBOT-obs.bag" ] || "$RCFD" corrupt --in "$BAG" --out "$OUT/$ROBOT-obs.bag" --element obs --mode random \
  --rate 0.3 --scale 1.0 --seed 0
echo "== 3. IQL and RCFD, $STEPS steps each =="
for algo in iql rcfd; do
  "$RCFD" train --algo $algo --bag "$OUT/$ROBOT-obs.bag" --config "config/$ROBOT.yaml" --steps "$STEPS" --seed 0 \
    --eval-every "$STEPS" --eval-episodes 10 --out "$OUT/${algo}_$ROBOT.rcfd" --run-dir "$OUT/${algo}_$ROBOT" --json \
    2> "$OUT/${algo}_$ROBOT.err" | tail -n 1 > "$OUT/${algo}_train.json"
  grep -v '^\[train\] step' "$OUT/${algo}_$ROBOT.err" | cut -c1-200 || true
  tail -n 1 "$OUT/${algo}_$ROBOT.err" | tr '\r' '\n' | tail -n 1 | cut -c1-160
done
echo "== 4. what RCFD's diagnoser found in the log =="
PLOT=""
if /usr/bin/python3 -c "import sklearn, matplotlib" 2>/dev/null; then PLOT="--plot $OUT/tsne.png"; fi
"$RCFD" analyze --model "$OUT/rcfd_$ROBOT.rcfd" --bag "$OUT/$ROBOT-obs.bag" --bootstrap 500 \
  --tsne-out "$OUT/features.csv" $PLOT --json | tee "$OUT/analyze.txt" | grep -v '^{' || true
tail -n 1 "$OUT/analyze.txt" > "$OUT/analyze.json"
echo "== 5. in MuJoCo with live observation corruption (rate 0.3): IQL, RCFD, RCFD without repair =="
"$RCFD" eval --env "$ROBOT" --model "$OUT/iql_$ROBOT.rcfd" --episodes 10 --seed 42 --obs-noise 0.3 --json | tail -n 1 > "$OUT/eval_iql.json"
"$RCFD" eval --env "$ROBOT" --model "$OUT/rcfd_$ROBOT.rcfd" --episodes 10 --seed 42 --json | tail -n 1 > "$OUT/eval_rcfd_clean.json"
echo "== 6. RCFD with repair on and off, in-process and through ROS: sim_node -> fault_injector_node (random, rate 0.3) -> policy_node =="
scripts/runtime_detection.sh "$RCFD" "$OUT/rcfd_$ROBOT.rcfd" "$ROBOT" "$OUT" 10 42 > /dev/null
grep -h '^\[monitor\]' "$OUT"/ros_repair_*.log || true
/usr/bin/python3 - "$OUT" "$ROBOT" "$STEPS" <<'PY' | tee "$OUT/summary.md"
import json, sys
out, robot, steps = sys.argv[1:4]
j = lambda n: json.load(open(f"{out}/{n}.json"))
a = j("analyze")
rows = [("IQL", j("eval_iql")), ("RCFD", j("inproc_repair_on")), ("RCFD, repair off", j("inproc_repair_off"))]
print(f"# make demo: {robot}, random observation corruption (rate 0.3, scale 1.0), {steps} training steps, seed 0\n")
print("| policy | live corruption | return | normalised score | detection precision / recall |")
print("|---|---|---|---|---|")
for name, e in rows:
    d = e.get("detection")
    det = f"{d['precision']:.3f} / {d['recall']:.3f}" if d else "–"
    print(f"| {name} | rate {e['obs_noise']} | {e['mean_return']:.1f} ± {e['std_return']:.1f} | {e['mean_normalized_score']:.1f} ± {e['std_normalized_score']:.1f} | {det} |")
c = j("eval_rcfd_clean")
print(f"| RCFD | none | {c['mean_return']:.1f} ± {c['std_return']:.1f} | {c['mean_normalized_score']:.1f} ± {c['std_normalized_score']:.1f} | – |")
for key, name in (("detection_with_duplicates", "offline repair of the log (duplicate check)"), ("detection_gcan_only", "GCAN alone")):
    o = next(e for e in a[key] if e["element"] == "observation")
    print(f"\n{name}: observations precision {o['precision']:.3f}, recall {o['recall']:.3f}, F1 {o['f1']:.3f}, "
          f"repair RMSE {o['repair_rmse_before']:.3f} -> {o['repair_rmse_after']:.3f} (std units)")
print("\nThrough ROS (launch/demo.launch, 10 episodes, seed 42; detection against rcfd/faults):\n")
print("| policy_node | return | normalised score | detection per channel P / R / F1 | per message P / R |")
print("|---|---|---|---|---|")
ros = {}
for repair in ("true", "false"):
    r = ros[repair] = j(f"ros_repair_{repair}")
    c, m = r["detection"]["channel"], r["detection"]["message"]
    print(f"| RCFD, repair {'on' if repair == 'true' else 'off'} | {r['mean_return']:.1f} ± {r['std_return']:.1f} | "
          f"{r['mean_normalized_score']:.1f} ± {r['std_normalized_score']:.1f} | {c['precision']:.3f} / {c['recall']:.3f} / {c['f1']:.3f} | "
          f"{m['precision']:.3f} / {m['recall']:.3f} |")
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for repair, style in (("true", "o-"), ("false", "s--")):
        e = ros[repair]["episodes"]
        ax.plot([x["episode"] for x in e], [x["normalized_score"] for x in e], style, label=f"repair {'on' if repair == 'true' else 'off'}")
    ax.set_xlabel("episode (seed 42 sequence)")
    ax.set_ylabel("D4RL normalised score")
    ax.set_title(f"{robot}: RCFD through ROS under live random faults (rate 0.3)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(f"{out}/returns.png", dpi=120)
    print(f"\nplot: {out}/returns.png")
except ImportError:
    print("\n(no matplotlib: no plot)")
mi = a["mutual_information"]
print(f"\nI(c; n) = {mi['nats']:.3f} nats, 95% CI [{mi['ci95'][0]:.3f}, {mi['ci95'][1]:.3f}]")
PY
echo "run folders: $OUT/iql_$ROBOT, $OUT/rcfd_$ROBOT; summary $OUT/summary.md"
