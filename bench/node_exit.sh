#!/usr/bin/env bash
# How long the nodes take to exit after a stop signal, against a bare roscpp node on roscpp's own
# shutdown path, beside a running chain (realtime sim_node -> fault_injector_node, with
# episode_monitor listening) on a private roscore.
# Each round starts policy_node, transition_recorder and a bare node (ros_bench listen), lets them
# run 3 s, then stops each (SIGTERM, SIGTERM, SIGINT) and times its exit.
# Usage: bench/node_exit.sh [ROUNDS] [BUSY]; BUSY busy loops run beside it as load (default 0).
# Results: runs/bench/node_exit.jsonl (one JSON line a round), a summary on stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH=/usr/bin:/bin:$PATH
ROUNDS=${1:-30}
BUSY=${2:-0}
set +u  # ROS's setup scripts read unset variables
# shellcheck disable=SC1091
source devel/setup.bash
set -u
PORT=$((12900 + $$ % 500))
export ROS_MASTER_URI=http://localhost:$PORT
mkdir -p runs/bench
OUT=runs/bench/node_exit.jsonl
TMPD=$(mktemp -d)
: > "$OUT"
roscore -p "$PORT" > "$TMPD/core.log" 2>&1 &
trap 'kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$TMPD"' EXIT
until rosparam list > /dev/null 2>&1; do sleep 0.2; done
rosparam set /use_sim_time false
B=devel/lib/rcfd_ros
MODEL=$PWD/bags/hopper-rcfd.rcfd
$B/sim_node __name:=exit_sim _robot:=hopper _mode:=realtime joint_states:=exit/raw > "$TMPD/sim.log" 2>&1 &
$B/fault_injector_node __name:=exit_faults _kind:=random _rate:=0.2 joint_states_in:=exit/raw \
  joint_states:=exit/states > "$TMPD/faults.log" 2>&1 &
$B/episode_monitor __name:=exit_monitor joint_states:=exit/raw > "$TMPD/monitor.log" 2>&1 &
for _ in $(seq "$BUSY"); do (while :; do :; done) & done
# stops $1 (a pid) with signal $2; SECS: seconds from the signal to its exit (not in a subshell:
# only this shell can wait for its children)
stop() {
  local t0 t1 rc=0
  t0=$(date +%s.%N)
  kill "-$2" "$1"
  wait "$1" || rc=$?
  if [ $rc -ne 0 ]; then echo "pid $1: exit status $rc after SIG$2" >&2; exit 1; fi
  t1=$(date +%s.%N)
  SECS=$(awk "BEGIN { printf \"%.3f\", $t1 - $t0 }")
}
for i in $(seq "$ROUNDS"); do
  $B/policy_node __name:=exit_policy _model:="$MODEL" joint_states:=exit/states > "$TMPD/policy.log" 2>&1 & P=$!
  $B/transition_recorder __name:=exit_recorder _robot:=hopper _output:="$TMPD/r.bag" joint_states:=exit/raw \
    > "$TMPD/recorder.log" 2>&1 & R=$!
  $B/ros_bench __name:=exit_bare listen joint_states:=exit/raw > /dev/null 2>&1 & N=$!
  sleep 3
  stop $P TERM; p=$SECS
  stop $R TERM; r=$SECS
  stop $N INT; n=$SECS
  echo "{\"round\":$i,\"busy\":$BUSY,\"policy_node\":$p,\"transition_recorder\":$r,\"bare\":$n,\"load\":$(cut -d' ' -f1 /proc/loadavg)}" \
    | tee -a "$OUT"
done
/usr/bin/python3 - "$OUT" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
for k in ("policy_node", "transition_recorder", "bare"):
    v = [r[k] for r in rows]
    print(f"{k}: mean {sum(v) / len(v):.3f} s, max {max(v):.3f} s over {len(v)} exits")
PY
