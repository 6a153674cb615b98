#!/usr/bin/env bash
# tsan.sh — ThreadSanitizer run of the code shared between the real-time thread and non-RT threads:
# the lock-free SPSC ring, the mailbox and the latency statistics (daemon/rt), the shared-memory torque
# exchange's seqlock blocks (daemon/exchange), the RT cycle with its
# telemetry hand-over (daemon/hdtorqued), and the control socket server's thread (daemon/ctl).
#
#   tools/tsan.sh [--build-dir DIR] [--jobs N] [--no-build | --build-only] [--only prog1,prog2]
#
# Builds DIR (default build-tsan/ in the repository) with -DHDT_SANITIZERS=thread (gcc, RelWithDebInfo,
# -DHDT_WERROR=ON, benchmarks off) — only the test programs below — and runs each program directly
# (every test in it), with TSAN_OPTIONS halt_on_error=0 so that all reports of a run are printed.
# Programs (those that exist in the tree are built and run):
#   rt_exchange_stress_test      tests/fuzz: two threads, millions of operations on ring/mailbox/histogram
#   exchange_stress_test         tests/exchange: client/RT threads hammering the shared-memory seqlock blocks
#   test_daemon_rt               tests/daemon: unit tests of daemon/rt
#   test_daemon_cycle            tests/daemon: the RT cycle with scripted I/O
#   ops_control_server_test      tests/ops: control server thread + hdtorquectl over a UNIX socket
#   ops_control_protocol_test    tests/ops: request parsing/serving
#
# No suppressions: every ThreadSanitizer report counts. (tools/test.sh runs this in CI, as
# --build-only, then --no-build, to time the two.)
#   --build-only   configure and build, run nothing
#   --no-build     run the programs already built in DIR
# A program fails when a test fails, when ThreadSanitizer reports a data race (or any other report),
# or when it does not finish in 600 s. Ends with "tsan: N passed, M failed" (N, M: tests; each
# program with sanitizer reports adds one failure) and exits 0 only when nothing failed
# (1 failure, 2 usage).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
SAN_TOOL=tsan build_dir=$ROOT/build-tsan
programs=(rt_exchange_stress_test exchange_stress_test test_daemon_rt test_daemon_cycle ops_control_server_test ops_control_protocol_test)
# shellcheck source=lib/sanitizer-run.sh
source "$ROOT/tools/lib/sanitizer-run.sh"
san_parse_args "$@"
san_select_programs

if [[ $build == 1 ]]; then
  echo "==== tsan.sh: build in $build_dir ===="
  san_configure thread
  existing=()
  known=$(ninja -C "$build_dir" -t targets all 2>/dev/null | sed 's/:.*//')
  for p in "${programs[@]}"; do
    if grep -qx -- "$p" <<<"$known"; then existing+=("$p"); else echo "tsan.sh: $p is not in this tree, skipped"; fi
  done
  san_build "${existing[@]}"
fi

if [[ $run == 0 ]]; then
  echo "tsan.sh: built ${programs[*]} in $build_dir"
  exit 0
fi

export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=0:second_deadlock_stack=1:history_size=4}
san_count_reports() {
  local races
  races=$(grep -c '^WARNING: ThreadSanitizer' "$1" || true)
  reports=$(grep -c '^SUMMARY: ThreadSanitizer' "$1" || true)
  report_status="$reports TSan reports ($races races)"
}
san_show_failure() {
  grep -E '^\[  FAILED  \]|^WARNING: ThreadSanitizer|^SUMMARY: ThreadSanitizer' "$1" | sort | uniq -c | head -n 20
}
san_run_programs 28 skip
