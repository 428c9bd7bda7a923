#!/usr/bin/env bash
# Refactoring guard: trains every algorithm briefly (and collects a short SAC log) with the binary
# of a base revision and with the working tree's binary, on the same inputs, and compares the
# bundles, checkpoints and logs byte for byte.
#   scripts/check_identical.sh BASE_REV [OUT_DIR]
# Builds BASE_REV in a git worktree under OUT_DIR (default /tmp/rcfd-identical) once, unless
# BASE_BIN names a base binary already built; the base side's outputs are kept per revision and
# reused. The working tree's binary is devel/lib/rcfd_ros/rcfd (run `make build` first; NEW_BIN
# names another).
# Exits 1 on any difference.
# Both runs happen on this machine with one thread, so the arithmetic is the same on both sides.
set -euo pipefail
export PATH=/usr/bin:/bin:$PATH
export OMP_NUM_THREADS=1
base=${1:?usage: scripts/check_identical.sh BASE_REV [OUT_DIR]}
out=${2:-/tmp/rcfd-identical}
repo=$(cd "$(dirname "$0")/.." && pwd)
new_bin=${NEW_BIN:-$repo/devel/lib/rcfd_ros/rcfd}
[ -x "$new_bin" ] || { echo "check_identical: $new_bin missing: run make build first" >&2; exit 2; }
rev=$(git -C "$repo" rev-parse --short "$base")
wt="$out/base-$rev"
mkdir -p "$out"
base_bin=${BASE_BIN:-$wt/devel/lib/rcfd_ros/rcfd}
cached=1
for algo in bc iql riql cql edac rcfd; do [ -f "$out/base-$rev.out/$algo/checkpoint.rcfd" ] || cached=0; done
if [ ! -x "$base_bin" ] && [ $cached = 0 ]; then
  [ -d "$wt" ] || git -C "$repo" worktree add --detach "$wt" "$rev" >/dev/null
  (cd "$wt" && catkin_make --directory "$wt" --build build -DCATKIN_DEVEL_PREFIX="$wt/devel" \
      -DCMAKE_BUILD_TYPE=Release -DCATKIN_ENABLE_TESTING=OFF -j"$(nproc)" rcfd > "$out/base-$rev.build.log" 2>&1) ||
    { tail -n 30 "$out/base-$rev.build.log"; exit 2; }
fi
# the base revision's whole hopper configuration (both sides read it), with fewer GCAN steps so
# the RCFD run takes seconds
cfg="$out/hopper-short-$rev.yaml"
git -C "$repo" show "$rev:config/hopper.yaml" | sed -e 's/^\( *gcan_steps:\) *[0-9]*/\1 200/' > "$cfg"
bag="$repo/bags/hopper-medium-replay.bag"
status=0
for algo in bc iql riql cql edac rcfd; do
  steps=300
  case $algo in cql|edac) steps=60 ;; esac
  for side in base new; do
    bin=$base_bin; d="$out/base-$rev.out"
    [ $side = new ] && { bin=$new_bin; d="$out/new"; }
    # the base side's result is kept and reused
    [ $side = base ] && [ -f "$d/$algo/model.rcfd" ] && [ -f "$d/$algo/checkpoint.rcfd" ] && continue
    rm -rf "$d/$algo" && mkdir -p "$d/$algo"
    # the same relative paths on both sides, so the producer strings in the files agree
    (cd "$d" && "$bin" train --algo $algo --bag "$bag" --config "$cfg" --steps $steps --seed 3 \
        --eval-episodes 1 --out $algo/model.rcfd --run-dir $algo > $algo.log 2>&1) ||
      { echo "check_identical: $side $algo failed:"; tail -n 5 "$d/$algo.log"; status=1; continue 2; }
  done
  for f in model.rcfd checkpoint.rcfd gcan.rcfd repair.json; do
    [ -f "$out/base-$rev.out/$algo/$f" ] || continue
    if cmp -s "$out/base-$rev.out/$algo/$f" "$out/new/$algo/$f"; then echo "same      $algo/$f"
    else echo "DIFFERENT $algo/$f"; status=1; fi
  done
done
# online collection: the log and the SAC policy
for side in base new; do
  bin=$base_bin; d="$out/base-$rev.out"
  [ $side = new ] && { bin=$new_bin; d="$out/new"; }
  [ $side = base ] && [ -f "$d/collect/c.bag" ] && continue
  rm -rf "$d/collect" && mkdir -p "$d/collect"
  (cd "$d/collect" && "$bin" collect --env hopper --max-steps 3000 --start-steps 1000 --eval-every 1500 --eval-episodes 2 \
      --seed 4 --out c.bag --policy-out c.sac.rcfd > c.log 2>&1) ||
    { echo "check_identical: $side collect failed:"; tail -n 5 "$d/collect/c.log"; status=1; }
done
for f in c.bag c.sac.rcfd; do
  if cmp -s "$out/base-$rev.out/collect/$f" "$out/new/collect/$f"; then echo "same      collect/$f"
  else echo "DIFFERENT collect/$f"; status=1; fi
done
[ $status = 0 ] && echo "check_identical: every bundle, checkpoint and log is byte-identical to $rev"
exit $status
