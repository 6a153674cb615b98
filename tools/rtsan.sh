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
SAN_TOOL=rtsan build_dir=$ROOT/build-rtsan
CC_RT=${HDT_RTSAN_CC:-clang-22} CXX_RT=${HDT_RTSAN_CXX:-clang++-22}
programs=(test_daemon_whole_cycle test_daemon_rt rt_exchange_stress_test test_control test_control_alloc
          test_control_closed_loop test_control_adaptation_safety)
# shellcheck source=lib/sanitizer-run.sh
source "$ROOT/tools/lib/sanitizer-run.sh"
san_parse_args "$@"
san_select_programs

if [[ $build == 1 ]]; then
  echo "==== rtsan.sh: build in $build_dir ($CXX_RT) ===="
  if ! command -v "$CXX_RT" >/dev/null 2>&1; then
    echo "rtsan.sh: $CXX_RT not found (tools/install-deps.sh installs clang-22 and libclang-rt-22-dev)" >&2
    echo "rtsan: 0 passed, 1 failed ($CXX_RT not found)"
    exit 1
  fi
  flags="-O1 -g1 -DNDEBUG"
  san_configure realtime -DCMAKE_C_COMPILER="$CC_RT" -DCMAKE_CXX_COMPILER="$CXX_RT" \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$flags" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$flags"
  san_build "${programs[@]}"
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
san_count_reports() {
  reports=$(grep -c 'ERROR: RealtimeSanitizer' "$1" || true)
  report_status="RTSan report (program stopped)"
}
san_show_failure() {
  grep -E -A12 '^\[  FAILED  \]|ERROR: RealtimeSanitizer' "$1" | head -n 40
}
san_run_programs 32 fail
