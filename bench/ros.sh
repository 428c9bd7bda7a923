#!/usr/bin/env bash
# The node suite's speed through ROS on Hopper (issue 7), on loopback with a private roscore:
#   1. baseline: a bare roscpp JointState -> Float64MultiArray ping-pong (ros_bench echo)
#   2. policy_node serving MODEL: callback-to-publish round trip p50/p99 and its compute time
#   3. policy_node under sustained HZ JointState input for SECONDS: dropped messages and latency
#      (callback to publish, and the state's age when its diagnosis is back: p50, p99, max); the
#      same with a second subscriber on every topic (3b) and with `rosbag record -a` running (3c)
#   4. sim_node + policy_node in lockstep: environment steps per second through ROS, and the
#      ratio to the ping-pong of step 1; with /use_sim_time and a /clock tick per step, with a tick
#      per 10 steps (sim_node's ~clock_every), and on wall time; each beside a ping-pong measured
#      right before it
#   5. the same loop with both as nodelets in one manager (intra-process, no TCP between them, the
#      loop in one thread), and its ratio to the two-process loop of step 4
# Usage: bench/ros.sh [MODEL] [SECONDS] [HZ]; results: runs/bench/ros.jsonl (one JSON line each).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH=/usr/bin:/bin:$PATH
MODEL=${1:-$PWD/bags/hopper-rcfd.rcfd}
SECONDS_FLOOD=${2:-60}
HZ=${3:-1000}
set +u  # ROS's setup scripts read unset variables
# shellcheck disable=SC1091
source devel/setup.bash
set -u
PORT=$((12400 + $$ % 500))
export ROS_MASTER_URI=http://localhost:$PORT
mkdir -p runs/bench
OUT=runs/bench/ros.jsonl
TMPD=$(mktemp -d)
: > "$OUT"
roscore -p "$PORT" > /tmp/rcfd_ros_bench_core.log 2>&1 &
CORE=$!
trap 'kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$TMPD"' EXIT
until rosparam list > /dev/null 2>&1; do sleep 0.2; done
rosparam set /use_sim_time false
B=devel/lib/rcfd_ros
run() {  # label, then the command; appends {"label":..., ...}
  local label=$1; shift
  local line
  line=$("$@" 2>/dev/null | tail -n 1)
  echo "{\"label\":\"$label\",${line#\{}" | tee -a "$OUT"
}
echo "== 1. bare roscpp ping-pong =="
$B/ros_bench echo & E=$!
run pingpong $B/ros_bench rtt 5000
kill $E; wait $E 2>/dev/null || true
echo "== 2. policy_node round trip ($MODEL) =="
$B/policy_node _model:="$MODEL" _max_repaired:=11 > /tmp/rcfd_ros_bench_policy.log 2>&1 & P=$!
run policy_rtt $B/ros_bench rtt 5000
echo "== 3. policy_node at $HZ Hz for $SECONDS_FLOOD s =="
run policy_flood $B/ros_bench flood "$HZ" "$SECONDS_FLOOD"
echo "== 3b. the same with a second subscriber on every topic (ros_bench listen) =="
$B/ros_bench listen __name:=ros_bench_listener > "$TMPD/listen.txt" 2>/dev/null & LST=$!
until rosnode list 2>/dev/null | grep -q ros_bench_listener; do sleep 0.2; done
run policy_flood_listener $B/ros_bench flood "$HZ" "$SECONDS_FLOOD"
kill -INT $LST; wait $LST 2>/dev/null || true
echo "{\"label\":\"listener_counts\",$(tail -n 1 "$TMPD/listen.txt" | sed 's/^{//')" | tee -a "$OUT"
echo "== 3c. the same with rosbag record -a =="
rosbag record -a -O "$TMPD/flood.bag" __name:=ros_bench_record > "$TMPD/record.log" 2>&1 & REC=$!
until rosnode list 2>/dev/null | grep -q ros_bench_record; do sleep 0.2; done
sleep 1  # rosbag record subscribes to the topics it finds on its first poll of the master
run policy_flood_rosbag $B/ros_bench flood "$HZ" "$SECONDS_FLOOD"
kill -INT $REC; wait $REC 2>/dev/null || true
# rosbag's wrapper can exit before its recorder has closed the bag (flood.bag.active until then)
for _ in $(seq 50); do [ -f "$TMPD/flood.bag" ] && break; sleep 0.2; done
echo "{\"label\":\"rosbag_counts\",$(/usr/bin/python3 - "$TMPD/flood.bag" <<'PY'
import json, sys, rosbag
try:
    t = rosbag.Bag(sys.argv[1]).get_type_and_topic_info().topics
    print(",".join(f'"{k.strip("/")}":{v.message_count}' for k, v in sorted(t.items())) + "}")
except Exception as e:  # the summary below says so instead of failing
    print(f'"error":{json.dumps(str(e))}' + "}")
PY
)" | tee -a "$OUT"
kill $P; wait $P 2>/dev/null || true
for setting in "true 1" "true 10" "false 1"; do
  read -r sim_time every <<< "$setting"
  label="lockstep_sim_time_$sim_time"
  [ "$every" = 1 ] || label="${label}_clock_every_$every"
  echo "== 4. lockstep sim_node + policy_node (/use_sim_time $sim_time, ~clock_every $every) =="
  # a ping-pong right before each loop: this VM's speed drifts within minutes, so each loop's
  # ratio is taken against the baseline measured next to it
  rosparam set /use_sim_time false
  $B/ros_bench echo & E=$!
  run "pingpong_before_$label" $B/ros_bench rtt 3000
  kill $E; wait $E 2>/dev/null || true
  rosparam set /use_sim_time $sim_time
  $B/sim_node _robot:=hopper _mode:=lockstep _clock_every:="$every" > /tmp/rcfd_ros_bench_sim.log 2>&1 & S=$!
  $B/policy_node _model:="$MODEL" _max_repaired:=11 > /tmp/rcfd_ros_bench_policy2.log 2>&1 & P=$!
  # the counter's own /clock subscription is remapped away: it would be a third receiver per step
  run "$label" $B/ros_bench lockstep 10 /clock:=/ros_bench_unused_clock
  kill $P $S; wait $P $S 2>/dev/null || true
done
echo "== 5. lockstep with sim_node and policy_node as nodelets in one manager (/use_sim_time true) =="
rosparam set /use_sim_time true
rosrun nodelet nodelet manager __name:=rcfd_bench_manager > /tmp/rcfd_ros_bench_manager.log 2>&1 & M=$!
rosrun nodelet nodelet load rcfd_ros/SimNodelet rcfd_bench_manager __name:=sim_node _robot:=hopper _mode:=lockstep \
  > /tmp/rcfd_ros_bench_sim3.log 2>&1 & L1=$!
rosrun nodelet nodelet load rcfd_ros/PolicyNodelet rcfd_bench_manager __name:=policy_node _model:="$MODEL" _max_repaired:=11 \
  > /tmp/rcfd_ros_bench_policy3.log 2>&1 & L2=$!
run lockstep_nodelets $B/ros_bench lockstep 10 /clock:=/ros_bench_unused_clock
kill $L1 $L2; wait $L1 $L2 2>/dev/null || true
kill $M; wait $M 2>/dev/null || true
/usr/bin/python3 - "$OUT" <<'PY'
import json, sys
r = {j["label"]: j for j in map(json.loads, open(sys.argv[1]))}
pp, rt = r["pingpong"], r["policy_rtt"]
print(f"ping-pong: {pp['per_second']:.0f} round trips/s, p50 {pp['p50_us']:.0f} us, p99 {pp['p99_us']:.0f} us")
print(f"policy_node round trip: p50 {rt['p50_us']:.0f} us, p99 {rt['p99_us']:.0f} us (compute p50 {rt['compute_p50_us']:.1f} us, p99 {rt['compute_p99_us']:.1f} us)")
for lab, what in (("policy_flood", "alone"), ("policy_flood_listener", "with a second subscriber on every topic"), ("policy_flood_rosbag", "with rosbag record -a")):
    fl = r[lab]
    print(f"policy_node at {fl['hz']:.0f} Hz for {fl['seconds']:.0f} s, {what}: {fl['sent']} sent, {fl['diagnosed']} processed ({fl['dropped']} dropped), {fl['answered']} commands back; "
          f"callback to publish p50 {fl['compute_p50_us']:.1f} us, p99 {fl['compute_p99_us']:.1f} us, max {fl['compute_max_us']:.0f} us; "
          f"state to diagnosis back p50 {fl['age_p50_us']:.0f} us, p99 {fl['age_p99_us']:.0f} us, max {fl['age_max_us']:.0f} us")
li, rb = r["listener_counts"], r["rosbag_counts"]
print(f"second subscriber received: {li['joint_states']} joint_states, {li['commands']} commands, {li['diagnoses']} diagnoses")
print(f"rosbag record -a kept: " + ", ".join(f"{k} {v}" for k, v in rb.items() if k != "label"))  # or its error
for lab, what in (("lockstep_sim_time_true", "/use_sim_time true, a /clock tick per step"),
                  ("lockstep_sim_time_true_clock_every_10", "/use_sim_time true, ~clock_every 10"),
                  ("lockstep_sim_time_false", "/use_sim_time false")):
    ls, near = r[lab], r[f"pingpong_before_{lab}"]
    print(f"lockstep through ROS ({what}): {ls['steps_per_second']:.0f} steps/s = {ls['steps_per_second'] / pp['per_second']:.2f} x the ping-pong rate "
          f"({ls['steps_per_second'] / near['per_second']:.2f} x the {near['per_second']:.0f} round trips/s measured right before it)")
ln, two = r["lockstep_nodelets"], r["lockstep_sim_time_true"]
print(f"lockstep in one nodelet manager (/use_sim_time true): {ln['steps_per_second']:.0f} steps/s = "
      f"{ln['steps_per_second'] / two['steps_per_second']:.2f} x the two-process loop")
PY
