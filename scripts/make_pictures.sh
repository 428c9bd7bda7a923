#!/usr/bin/env bash
# The README's pictures (docs/images/), rendered headless with `rcfd render` (MuJoCo on OSMesa,
# ffmpeg). The hopper pictures use the shipped bundle; walker2d and halfcheetah use the RCFD models
# of the table1 grid (`rcfd sweep run sweeps/table1.yaml` writes them under runs/sweeps/table1/).
# The rviz screenshot is scripts/rviz_screenshot.sh's.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
rcfd=$root/devel/lib/rcfd_ros/rcfd
out=$root/docs/images
runs=$root/runs/sweeps/table1/runs
mkdir -p "$out"
frame=(--width 240 --height 240)
"$rcfd" render --model "$root/bags/hopper-rcfd.rcfd" --env hopper --seed 2 --steps 120 --frames 4 "${frame[@]}" \
  --out "$out/robot-hopper.png"
for robot in walker2d halfcheetah; do
  model=$(ls "$runs"/rcfd-$robot-medium-replay-clean-default-s0-n20000-*/model.rcfd 2>/dev/null | head -1)
  [ -n "$model" ] || { echo "make_pictures: no table1 RCFD model for $robot under $runs" >&2; exit 1; }
  steps=120; [ "$robot" = halfcheetah ] && steps=200
  "$rcfd" render --model "$model" --env "$robot" --seed 2 --steps "$steps" --frames 4 "${frame[@]}" \
    --out "$out/robot-$robot.png"
done
# the random observation attack (30 % of steps, every channel +- 1 std), repair on and off
for repair in on off; do
  flag=""; [ "$repair" = off ] && flag=--no-repair
  "$rcfd" render --model "$root/bags/hopper-rcfd.rcfd" --env hopper --seed 2 --obs-noise 0.3 $flag --steps 120 \
    --frames 6 "${frame[@]}" --out "$out/hopper-repair-$repair.png"
done
"$rcfd" render --model "$root/bags/hopper-rcfd.rcfd" --env hopper --seed 2 --obs-noise 0.3 --steps 130 \
  --width 400 --height 300 --out "$out/hopper-rcfd.gif"
# detection over that episode against the truth
trace=$(mktemp --suffix=.csv)
"$rcfd" eval --model "$root/bags/hopper-rcfd.rcfd" --env hopper --episodes 1 --seed 2 --obs-noise 0.3 --trace "$trace" \
  > /dev/null
/usr/bin/python3 "$root/src/rcfd_ros/scripts/plot_trace.py" "$trace" "$out/hopper-detection.png"
rm -f "$trace"
# the t-SNE of c and n on make demo's corrupted log (runs/demo/hopper-obs.bag; needs python3-sklearn)
if [ -f "$root/runs/demo/hopper-obs.bag" ]; then
  feats=$(mktemp --suffix=.csv)
  PATH=/usr/bin:$PATH "$rcfd" analyze --model "$root/bags/hopper-rcfd.rcfd" --bag "$root/runs/demo/hopper-obs.bag" \
    --tsne-out "$feats" --plot "$out/hopper-tsne.png" > /dev/null
  rm -f "$feats"
else
  echo "make_pictures: no runs/demo/hopper-obs.bag (make demo makes it): the t-SNE picture is not redrawn" >&2
fi
