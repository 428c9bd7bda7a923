#!/usr/bin/env bash
# A headless screenshot of `roslaunch launch/demo.launch rviz:=true`: Xvfb, rviz, ffmpeg's x11grab.
# Usage: scripts/rviz_screenshot.sh OUT.png [SECONDS] [demo.launch args...]
# Needs rviz, xvfb and ffmpeg (Debian: apt-get install rviz xvfb ffmpeg) and a built workspace.
set -euo pipefail
out=${1:?usage: scripts/rviz_screenshot.sh OUT.png [SECONDS] [demo.launch args...]}
wait_s=${2:-20}
shift $(( $# >= 2 ? 2 : 1 ))
root=$(cd "$(dirname "$0")/.." && pwd)
for tool in Xvfb rviz ffmpeg; do
  command -v "$tool" >/dev/null || { echo "rviz_screenshot: $tool not found (apt-get install xvfb rviz ffmpeg)" >&2; exit 2; }
done
export PATH=/usr/bin:$PATH
# shellcheck disable=SC1091
set +u; source "$root/devel/setup.bash"; set -u
export ROS_HOME=${ROS_HOME:-$root/build/ros_home}
display=:$(( 90 + RANDOM % 100 ))
Xvfb "$display" -screen 0 1280x720x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
export ROS_MASTER_URI=http://localhost:$(( 20000 + RANDOM % 10000 ))
log=$(mktemp)
DISPLAY=$display roslaunch -p "${ROS_MASTER_URI##*:}" "$root/launch/demo.launch" rviz:=true episodes:=0 "$@" >"$log" 2>&1 &
launch=$!
cleanup() { kill -INT "$launch" 2>/dev/null || true; wait "$launch" 2>/dev/null || true; kill "$xvfb" 2>/dev/null || true; rm -f "$log"; }
trap cleanup EXIT
sleep "$wait_s"
kill -0 "$launch" 2>/dev/null || { echo "rviz_screenshot: the demo launch ended early:" >&2; tail -20 "$log" >&2; exit 1; }
tmp="$out.tmp.png"
ffmpeg -loglevel error -y -f x11grab -draw_mouse 0 -video_size 1280x720 -i "$display" -frames:v 1 "$tmp"
mv "$tmp" "$out"
echo "$out: rviz after ${wait_s} s of demo.launch rviz:=true $*"
