#!/usr/bin/env bash
# One entry point for a fresh Debian 12 machine (run as root):
#   deploy/setup.sh demo           install, build, run the demo
#   deploy/setup.sh test           install, build, run the test suite
#   deploy/setup.sh test-sanitize  the same under ASan + UBSan (build-asan/)
#   deploy/setup.sh test-slurm     also install Slurm + munge, run the real Slurm test (ctest -L slurm)
#   deploy/setup.sh bench          install, build, run the benchmarks
#   deploy/setup.sh build          install and build only
# Environment: BUILD_DIR (default build), JOBS (default nproc),
# GRANLAB_LONG=1 runs the long physics tests at full length.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
JOBS=${JOBS:-$(nproc)}

APT_PACKAGES=(build-essential cmake ninja-build git pkg-config
  libeigen3-dev libssl-dev nlohmann-json3-dev libcli11-dev libgtest-dev libbenchmark-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libsqlite3-dev libspdlog-dev
  gnuplot-nox lammps python3 systemd)

install_deps() {  # install_deps [PACKAGE...] (default: APT_PACKAGES)
  local missing=() want=("$@")
  ((${#want[@]})) || want=("${APT_PACKAGES[@]}")
  for p in "${want[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if ((${#missing[@]})); then
    echo "setup: installing ${missing[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq -o DPkg::Lock::Timeout=600 --no-install-recommends "${missing[@]}" >/dev/null
  fi
}

build() {  # build DIR [extra cmake args]
  local dir=$1; shift
  cmake -S "$ROOT" -B "$dir" -G Ninja "$@" >/dev/null
  cmake --build "$dir" -j "$JOBS"
}

cmd=${1:-}
case "$cmd" in
  build)
    install_deps; build "${BUILD_DIR:-build}" ;;
  test)
    install_deps; build "${BUILD_DIR:-build}"
    # The Slurm test (label slurm) starts daemons as root: `setup.sh test-slurm` runs it.
    ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -j "$JOBS" -LE slurm ;;
  test-slurm)
    install_deps
    install_deps slurmctld slurmd slurm-client munge
    build "${BUILD_DIR:-build}"
    # Here a skip (no root, no Slurm) is a failure.
    GRANLAB_SLURM_REQUIRED=1 ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -L slurm --no-tests=error ;;
  test-sanitize)
    install_deps; build build-asan -DGRANLAB_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
    ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
      ctest --test-dir build-asan --output-on-failure -j "$JOBS" -LE 'slurm|deploy' ;;
  bench)
    install_deps; build "${BUILD_DIR:-build}"
    "${BUILD_DIR:-build}/bin/granlab-bench" "${@:2}" ;;
  demo)
    install_deps; build "${BUILD_DIR:-build}"
    exec "$ROOT/deploy/demo.sh" "${BUILD_DIR:-build}" ;;
  *)
    sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
