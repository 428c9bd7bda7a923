#!/usr/bin/env bash
# make fuzz: runs each libFuzzer target of build-fuzz for a set time and writes a report.
#   scripts/fuzz.sh BUILD_DIR SECONDS TARGET...
# Each target starts from its seed corpus (test/fuzz/corpus/<target>) and the inputs it found in
# earlier runs (BUILD_DIR/corpus/<target>); a crash is kept in BUILD_DIR/crashes/<target>/ (copy
# it to test/fuzz/regressions/<target>/ once fixed: the smoke test replays it in make test).
# The report (executions, coverage, corpus, crashes found by this run per target) is
# BUILD_DIR/fuzz-report.md.
set -uo pipefail
build=$1; seconds=$2; shift 2
root=$(cd "$(dirname "$0")/.." && pwd)
report=$build/fuzz-report.md
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
{
  echo "| target | seconds | executions | exec/s | coverage (edges) | corpus | crashes |"
  echo "|---|---:|---:|---:|---:|---:|---:|"
} > "$report.tmp"
total_crashes=0
for t in "$@"; do
  bin=$build/fuzz_$t
  [ -x "$bin" ] || { echo "[fuzz] no binary $bin" >&2; exit 2; }
  mkdir -p "$build/corpus/$t" "$build/crashes/$t"
  log=$build/fuzz-$t.log
  stamp=$build/crashes/$t/.started; touch "$stamp"  # crashes of this run: the files newer than this
  echo "[fuzz] $t for ${seconds} s (log: $log)"
  # -rss_limit_mb: a reader that allocates what a length field claims is a finding, not an OOM of
  # the machine; -timeout: an input that takes 10 s is a hang
  ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1 \
    "$bin" -max_total_time="$seconds" -rss_limit_mb=3072 -malloc_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    -artifact_prefix="$build/crashes/$t/" "$build/corpus/$t" "$root/test/fuzz/corpus/$t" > "$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+')
  corpus=$(find "$build/corpus/$t" -type f | wc -l)
  crashes=$(find "$build/crashes/$t" -type f -newer "$stamp" | wc -l)
  total_crashes=$((total_crashes + crashes))
  echo "| $t | $seconds | ${execs:-?} | ${rate:-?} | ${cov:-?} | $corpus | $crashes |" >> "$report.tmp"
  if [ "$rc" -ne 0 ]; then
    echo "[fuzz] $t stopped with status $rc: the input is in $build/crashes/$t/; what it found:" >&2
    grep -m1 -B2 -A12 -E 'ERROR: (AddressSanitizer|libFuzzer)|runtime error|terminate called|Violation' "$log" >&2
  fi
done
{
  echo
  echo "CPU: $cpu; $(date -u +%Y-%m-%d); $seconds s per target; commit $(git -C "$root" rev-parse --short HEAD)"
} >> "$report.tmp"
mv "$report.tmp" "$report"
cat "$report"
[ "$total_crashes" -eq 0 ]
