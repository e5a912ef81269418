#!/usr/bin/env bash
# One entry point for a fresh Debian 12 machine (run as root):
#   deploy/setup.sh demo           install, build, run the demo
#   deploy/setup.sh test           install, build, run the test suite
#   deploy/setup.sh test-sanitize  the same under ASan + UBSan (build-asan/)
#   deploy/setup.sh test-slurm     also install Slurm + munge, run the real Slurm test (ctest -L slurm)
#   deploy/setup.sh test-lammps    the whole loading protocol side by side with LAMMPS, CI form (ctest -L lammps)
#   deploy/setup.sh bench          install, build, run the benchmarks
#   deploy/setup.sh fuzz           clang + libFuzzer (ASan+UBSan) on the scene parser and the
#                                  request validation, FUZZ_SECONDS (60) each (build-fuzz/)
#   deploy/setup.sh build          install and build only
# Environment: BUILD_DIR (default build), JOBS (default nproc),
# GRANLAB_LONG=1 runs the long physics tests at full length.
# FUZZ_SECONDS (default 60) is the time per fuzz target of `fuzz`.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
JOBS=${JOBS:-$(nproc)}

APT_PACKAGES=(build-essential cmake ninja-build git pkg-config
  libeigen3-dev libssl-dev nlohmann-json3-dev libcli11-dev libgtest-dev libbenchmark-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libsqlite3-dev libspdlog-dev
  gnuplot-nox lammps python3 systemd
  python3-grpcio python3-protobuf python3-pandas python3-pytest python3-matplotlib python3-tqdm
  python3-venv python3-pip
  libboost-dev libcpp-httplib-dev libjs-chart.js chromium
  python3-vtk9)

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
    ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -j "$JOBS" -LE 'slurm|lammps' ;;
  test-lammps)
    install_deps; build "${BUILD_DIR:-build}"
    # lmp comes with the packages above (APT_PACKAGES has lammps).
    ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -L lammps --no-tests=error ;;
  test-slurm)
    install_deps
    install_deps slurmctld slurmd slurm-client munge
    build "${BUILD_DIR:-build}"
    # Here a skip (no root, no Slurm) is a failure.
    GRANLAB_SLURM_REQUIRED=1 ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -L slurm --no-tests=error ;;
  test-sanitize)
    install_deps; build build-asan -DGRANLAB_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
    ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
      ctest --test-dir build-asan --output-on-failure -j "$JOBS" -LE 'slurm|deploy|lammps|python|browser' ;;
  bench)
    install_deps; build "${BUILD_DIR:-build}"
    "${BUILD_DIR:-build}/bin/granlab-bench" "${@:2}" ;;
  fuzz)
    install_deps
    if ! command -v clang++ >/dev/null; then
      echo "setup: installing clang" >&2
      export DEBIAN_FRONTEND=noninteractive
      apt-get update -qq
      apt-get install -y -qq -o DPkg::Lock::Timeout=600 --no-install-recommends clang >/dev/null
    fi
    cmake -S "$ROOT" -B build-fuzz -G Ninja -DGRANLAB_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ \
      -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
    cmake --build build-fuzz -j "$JOBS" --target fuzz_scene fuzz_request
    # Each target starts from a scratch copy of its checked-in corpus; new
    # interesting inputs stay in build-fuzz/, a crash input is written to
    # build-fuzz/crash-* (add it to tests/fuzz/corpus/<target>/ with the fix).
    for t in scene request; do
      work=build-fuzz/corpus-$t
      mkdir -p "$work"
      cp -n tests/fuzz/corpus/$t/* "$work"/
      dict=()
      [[ -f tests/fuzz/$t.dict ]] && dict=(-dict=tests/fuzz/$t.dict)
      echo "setup: fuzzing $t for ${FUZZ_SECONDS:-60} s" >&2
      rc=0
      UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ASAN_OPTIONS=detect_leaks=1 \
        build-fuzz/bin/fuzz_$t "$work" "${dict[@]}" -max_total_time="${FUZZ_SECONDS:-60}" \
        -max_len=65536 -rss_limit_mb=2048 -timeout=10 -artifact_prefix=build-fuzz/crash-$t- \
        -print_final_stats=1 >build-fuzz/fuzz-$t.log 2>&1 || rc=$?
      grep -E "^(Done|stat::number_of_executed_units|stat::new_units_added|stat::peak_rss_mb)|ERROR|SUMMARY" \
        build-fuzz/fuzz-$t.log || true
      if ((rc)); then
        tail -60 build-fuzz/fuzz-$t.log >&2
        echo "setup: fuzz_$t found a failing input (build-fuzz/crash-$t-*)" >&2
        exit 1
      fi
    done ;;
  demo)
    install_deps; build "${BUILD_DIR:-build}"
    exec "$ROOT/deploy/demo.sh" "${BUILD_DIR:-build}" ;;
  *)
    sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
