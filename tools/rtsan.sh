#!/usr/bin/env bash
# rtsan.sh — RealtimeSanitizer run of the real-time path: every call of a function marked
# HDT_NONBLOCKING (common/rt_annotations.h: the bus cycle, the control law and its parts, the
# lock-free ring, mailbox and latency histogram) is a real-time context, in which any allocation,
# lock, sleep or system call stops the program with a report. The only calls allowed there are the
# cycle's CAN send/receive and its absolute-time wait (HDT_RT_INTENDED_SYSCALL, docs/reliability.md).
#
#   tools/rtsan.sh [--build-dir DIR] [--jobs N] [--no-build | --build-only] [--only prog1,prog2]
#
# Builds DIR (default build-rtsan/ in the repository) with clang 22 (HDT_RTSAN_CC / HDT_RTSAN_CXX,
# default clang-22 / clang++-22), -DHDT_SANITIZERS=realtime, RelWithDebInfo at -O1 -g1,
# -DHDT_WERROR=ON, benchmarks off — only the test programs below — and runs each program directly
# (every test in it) with RTSAN_OPTIONS halt_on_error=1 (the first report ends the program, exit
# status non-zero). Programs:
#   test_daemon_whole_cycle        tests/daemon: BusCycle + TorqueLaw + telemetry through faults and commands
#   test_daemon_rt                 tests/daemon: ring, mailbox, histogram, RT thread, the periodic wait
#   rt_exchange_stress_test        tests/fuzz: two threads, millions of ring/mailbox/histogram operations
#   test_control                   tests/control: TorqueController, AFC, estimator, references
#   test_control_alloc             tests/control: controller steps in every AFC mode
#   test_control_closed_loop       tests/control: closed loops on plants the controller was not told about
#   test_control_adaptation_safety tests/control: the AFC's divergence guard
# (test_daemon_cycle is not among them: its scripted drive records frames in std::vector inside the
# cycle's I/O calls, test bookkeeping that RTSan rightly reports; the whole-cycle test covers the
# cycle with an allocation-free simulated bus.)
#   --build-only   configure and build, run nothing
#   --no-build     run the programs already built in DIR
# A program fails when a test fails, when RTSan reports anything, or when it does not finish in
# 600 s. Ends with "rtsan: N passed, M failed" (N, M: tests; a program stopped by a report adds one
# failure) and exits 0 only when nothing failed (1 failure, 2 usage).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
build_dir=$ROOT/build-rtsan jobs=${HDT_JOBS:-2} build=1 run=1 only=""
CC_RT=${HDT_RTSAN_CC:-clang-22} CXX_RT=${HDT_RTSAN_CXX:-clang++-22}
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build-dir) [[ $# -ge 2 ]] || { echo "rtsan.sh: --build-dir needs a directory" >&2; exit 2; }; build_dir=$2; shift ;;
    --build-dir=*) build_dir=${1#*=} ;;
    --jobs) [[ $# -ge 2 ]] || { echo "rtsan.sh: --jobs needs a number" >&2; exit 2; }; jobs=$2; shift ;;
    --jobs=*) jobs=${1#*=} ;;
    --no-build) build=0 ;;
    --build-only) run=0 ;;
    --only) [[ $# -ge 2 ]] || { echo "rtsan.sh: --only needs a list" >&2; exit 2; }; only=$2; shift ;;
    --only=*) only=${1#*=} ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "rtsan.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "rtsan.sh: --jobs '$jobs' is not a positive number" >&2; exit 2; }

programs=(test_daemon_whole_cycle test_daemon_rt rt_exchange_stress_test test_control test_control_alloc
          test_control_closed_loop test_control_adaptation_safety)
if [[ -n $only ]]; then
  IFS=, read -r -a wanted <<<"$only"
  for w in "${wanted[@]}"; do
    printf '%s\n' "${programs[@]}" | grep -qx -- "$w" || { echo "rtsan.sh: unknown program '$w' (programs: ${programs[*]})" >&2; exit 2; }
  done
  programs=("${wanted[@]}")
fi

mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd -P)
if [[ $build == 1 ]]; then
  echo "==== rtsan.sh: build in $build_dir ($CXX_RT) ===="
  if ! command -v "$CXX_RT" >/dev/null 2>&1; then
    echo "rtsan.sh: $CXX_RT not found (tools/install-deps.sh installs clang-22 and libclang-rt-22-dev)" >&2
    echo "rtsan: 0 passed, 1 failed ($CXX_RT not found)"
    exit 1
  fi
  flags="-O1 -g1 -DNDEBUG"
  if ! cmake -S "$ROOT" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHDT_WERROR=ON \
        -DCMAKE_C_COMPILER="$CC_RT" -DCMAKE_CXX_COMPILER="$CXX_RT" \
        "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$flags" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$flags" \
        -DHDT_SANITIZERS=realtime -DHDT_BUILD_BENCHMARKS=OFF >"$build_dir/rtsan-configure.log" 2>&1; then
    cat "$build_dir/rtsan-configure.log" >&2
    echo "rtsan: 0 passed, 1 failed (cmake configure failed)"
    exit 1
  fi
  if ! cmake --build "$build_dir" -j "$jobs" --target "${programs[@]}"; then
    echo "rtsan: 0 passed, 1 failed (build failed)"
    exit 1
  fi
fi

if [[ $run == 0 ]]; then
  echo "rtsan.sh: built ${programs[*]} in $build_dir"
  exit 0
fi

# Reports name functions and lines when an llvm-symbolizer is there (Debian: package llvm-NN).
symbolizer=""
for s in llvm-symbolizer-22 /usr/lib/llvm-22/bin/llvm-symbolizer llvm-symbolizer; do
  if command -v "$s" >/dev/null 2>&1; then symbolizer=$(command -v "$s"); break; fi
done
export RTSAN_OPTIONS=${RTSAN_OPTIONS:-halt_on_error=1${symbolizer:+:external_symbolizer_path=$symbolizer}}
passed=0 failed=0 rows=()
mkdir -p "$build_dir/rtsan-logs"
for p in "${programs[@]}"; do
  exe=$build_dir/tests/$p
  if [[ ! -x $exe ]]; then
    failed=$((failed + 1))
    rows+=("$(printf '%-32s not built' "$p")")
    continue
  fi
  log=$build_dir/rtsan-logs/$p.log
  echo "==== rtsan.sh: $p ===="
  t0=$(date +%s)
  set +e
  (cd "$build_dir/tests" && timeout 600 "$exe" --gtest_color=no) </dev/null >"$log" 2>&1
  rc=$?
  set -e
  dt=$(( $(date +%s) - t0 ))
  ok=$(sed -nE 's/^\[  PASSED  \] ([0-9]+) tests?\..*/\1/p' "$log" | tail -n 1)
  bad=$(sed -nE 's/^\[  FAILED  \] ([0-9]+) tests?, listed below:.*/\1/p' "$log" | tail -n 1)
  reports=$(grep -c 'ERROR: RealtimeSanitizer' "$log" || true)
  ok=${ok:-0} bad=${bad:-0}
  passed=$((passed + ok)) failed=$((failed + bad))
  status=ok
  if [[ $reports -gt 0 ]]; then failed=$((failed + 1)); status="RTSan report (program stopped)"; fi
  if [[ $rc -eq 124 ]]; then failed=$((failed + 1)); status="timed out"; fi
  if [[ $rc -ne 0 && $bad -eq 0 && $reports -eq 0 && $rc -ne 124 ]]; then failed=$((failed + 1)); status="exit status $rc"; fi
  rows+=("$(printf '%-32s %4s passed %3s failed %5s s  %s' "$p" "$ok" "$bad" "$dt" "$status")")
  if [[ $status != ok || $bad -ne 0 ]]; then
    grep -E -A12 '^\[  FAILED  \]|ERROR: RealtimeSanitizer' "$log" | head -n 40
    echo "(full log: $log)"
  fi
done

echo
echo "==== rtsan.sh: summary (logs in $build_dir/rtsan-logs) ===="
printf '%s\n' "${rows[@]}"
echo "rtsan: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
