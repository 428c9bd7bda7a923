#!/usr/bin/env bash
# Installs the Debian 12 packages rcfd needs (only the missing ones; apt-get update once first).
set -euo pipefail
pkgs=(
  build-essential cmake pkg-config
  catkin ros-core-dev libroscpp-dev librosbag-dev libstd-msgs-dev libsensor-msgs-dev
  librostest-dev python3-rostest python3-rosunit python3-roslaunch python3-rosbag rosbash
  ros-message-generation ros-message-runtime python3-catkin-pkg
  libdiagnostic-updater-dev libdiagnostic-msgs-dev python3-diagnostic-msgs libstd-srvs-dev libros-rosgraph-msgs-dev
  libnodelet-dev libnodeletlib-dev libnodeletlib-tools pluginlib-dev
  libdynamic-reconfigure-config-init-mutex-dev python3-dynamic-reconfigure
  liburdf-dev libtf2-ros-dev libvisualization-msgs-dev libgeometry-msgs-dev ros-robot-state-publisher
  libosmesa6-dev ffmpeg
  libbz2-dev libroslz4-dev
  libmujoco-dev libqhull-dev libeigen3-dev nlohmann-json3-dev libcli11-dev libyaml-cpp-dev zlib1g-dev
  libgtest-dev googletest clang-format
  parallel python3-matplotlib python3-sklearn
  slurm-wlm munge
  python3-onnx python3-numpy
)
# the robot in rviz: the URDF reader, tf, markers and Debian's robot_state_publisher; rcfd render:
# MuJoCo's renderer on OSMesa (headless, no GPU) and ffmpeg for the films and strips; rviz itself
# is only for people looking (RCFD_VIEW_DEPS=1 adds it and Xvfb, for scripts/rviz_screenshot.sh)
# rcfd sweep: GNU parallel runs grids locally, matplotlib draws the reports' plots; Slurm and munge
# are for the test that submits a sweep to a single-node Slurm cluster started on localhost; the
# onnx package checks and runs the models of `rcfd export --onnx` (scripts/onnx_run.py); scikit-learn
# draws the t-SNE of c and n (`rcfd analyze --plot`, the demo)
if [ "${RCFD_VIEW_DEPS:-0}" = 1 ]; then pkgs+=(rviz xvfb); fi
# benchmark references (PyTorch on OpenBLAS) only when asked: RCFD_BENCH_DEPS=1
if [ "${RCFD_BENCH_DEPS:-0}" = 1 ]; then pkgs+=(python3-torch libopenblas-dev); fi
# make fuzz: clang's libFuzzer, its sanitizer runtimes and OpenMP runtime: RCFD_FUZZ_DEPS=1
if [ "${RCFD_FUZZ_DEPS:-0}" = 1 ]; then pkgs+=(clang libfuzzer-14-dev libclang-rt-14-dev libomp-dev); fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
echo "[deps] installing: ${missing[*]}"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends "${missing[@]}"
