#!/usr/bin/env bash
# make stress: runs `make test` several times in a row while training jobs load the machine, and
# writes a report of every round (summary line, failed tests, duration, load average).
#   scripts/stress_test.sh [ROUNDS [JOBS]]        (defaults: 5 rounds, 2 training jobs)
# STRESS_LOAD replaces the training jobs by one command that is started once beside the rounds and
# stopped after them (e.g. a sweep: STRESS_LOAD="rcfd sweep run sweeps/table1.yaml -j 2").
# Every job's output and each round's log are in build/stress/; the report is
# build/stress/stress-report.md. Exits non-zero when any round failed.
set -uo pipefail
rounds=${1:-5}; jobs=${2:-2}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
export PATH=/usr/bin:/bin:$PATH
out=$root/build/stress
rm -rf "$out"; mkdir -p "$out"
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
cores=$(nproc)

# the tree must build before the load starts: the training jobs use its rcfd
make build > "$out/build.log" 2>&1 || { tail -n 40 "$out/build.log"; echo "[stress] make build failed" >&2; exit 2; }
rcfd=$root/devel/lib/rcfd_ros/rcfd

# each training job runs in its own run folder, over and over until the rounds are done: IQL on
# the shipped hopper log, a budget long enough that one run outlasts several tests
load_pids=()
start_load() {
  if [ -n "${STRESS_LOAD:-}" ]; then
    setsid bash -c "source '$root/devel/setup.bash'; exec $STRESS_LOAD" > "$out/load.log" 2>&1 &
    load_pids+=($!)
    return
  fi
  for j in $(seq 1 "$jobs"); do
    setsid bash -c "while :; do rm -rf '$out/job$j'; OMP_NUM_THREADS=1 '$rcfd' train --algo iql \
      --bag '$root/bags/hopper-medium-replay.bag' --config '$root/config/hopper.yaml' --steps 200000 \
      --seed $j --eval-every 50000 --eval-episodes 2 --out '$out/job$j/policy.rcfd' \
      --run-dir '$out/job$j' >> '$out/job$j.log' 2>&1; done" > /dev/null 2>&1 &
    load_pids+=($!)
  done
}
stop_load() {
  for p in "${load_pids[@]}"; do kill -TERM -- "-$p" 2> /dev/null; done
  for p in "${load_pids[@]}"; do wait "$p" 2> /dev/null; done
  load_pids=()
}
trap 'stop_load; exit 130' INT TERM
start_load
sleep 5
for p in "${load_pids[@]}"; do
  kill -0 "$p" 2> /dev/null || { echo "[stress] the load did not start (see $out/)" >&2; exit 2; }
done
load_desc=${STRESS_LOAD:-"$jobs training jobs (rcfd train --algo iql on bags/hopper-medium-replay.bag, restarted when done)"}

{
  echo "# make test under load"
  echo
  echo "- machine: $cpu, $cores cores; commit $(git rev-parse --short HEAD 2> /dev/null || echo '?'); $(date -u '+%Y-%m-%d %H:%M UTC')"
  echo "- load beside every round: $load_desc"
  echo "- command: scripts/stress_test.sh $rounds $jobs"
  echo
  echo "| round | result | summary | minutes | load average (1 min) at the end | failed tests |"
  echo "|---:|---|---|---:|---:|---|"
} > "$out/stress-report.md.tmp"

failed_rounds=0
for r in $(seq 1 "$rounds"); do
  t0=$(date +%s)
  echo "[stress] round $r of $rounds (log: $out/round$r.log)"
  make test > "$out/round$r.log" 2>&1
  rc=$?
  t1=$(date +%s)
  summary=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$out/round$r.log" | tail -1)
  failed=$(grep -E '^FAILED: ' "$out/round$r.log" | sed 's/^FAILED: //; s/ (.*//' | sort -u | tr '\n' ' ' | sed 's/ $//')
  loadavg=$(cut -d' ' -f1 /proc/loadavg)
  for p in "${load_pids[@]}"; do
    kill -0 "$p" 2> /dev/null || echo "[stress] warning: a load job stopped during round $r" >&2
  done
  if [ "$rc" -eq 0 ]; then result=pass; else result=FAIL; failed_rounds=$((failed_rounds + 1)); fi
  mins=$(awk -v s=$((t1 - t0)) 'BEGIN { printf "%.1f", s / 60 }')
  echo "| $r | $result | ${summary:-no summary line} | $mins | $loadavg | ${failed:--} |" >> "$out/stress-report.md.tmp"
  echo "[stress] round $r: $result (${summary:-no summary line}, $mins min)"
done
stop_load
{
  echo
  echo "$((rounds - failed_rounds)) of $rounds rounds passed."
} >> "$out/stress-report.md.tmp"
mv "$out/stress-report.md.tmp" "$out/stress-report.md"
cat "$out/stress-report.md"
[ "$failed_rounds" -eq 0 ]
