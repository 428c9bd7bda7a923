#!/usr/bin/env bash
# `make demo`: the main job on the shipped data. Until the environments and datasets land
# (issues "MuJoCo locomotion environments..." and later), it exercises the learning engine:
# the engine benchmark against PyTorch on this machine.
set -euo pipefail
RCFD="$1"
RCFD_BENCH_DEPS=1 bash "$(dirname "$0")/deps.sh"
"$RCFD" bench engine
