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
build_dir=$ROOT/build-tsan jobs=${HDT_JOBS:-2} build=1 run=1 only=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build-dir) [[ $# -ge 2 ]] || { echo "tsan.sh: --build-dir needs a directory" >&2; exit 2; }; build_dir=$2; shift ;;
    --build-dir=*) build_dir=${1#*=} ;;
    --jobs) [[ $# -ge 2 ]] || { echo "tsan.sh: --jobs needs a number" >&2; exit 2; }; jobs=$2; shift ;;
    --no-build) build=0 ;;
    --build-only) run=0 ;;
    --only) [[ $# -ge 2 ]] || { echo "tsan.sh: --only needs a list" >&2; exit 2; }; only=$2; shift ;;
    --only=*) only=${1#*=} ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "tsan.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "tsan.sh: --jobs '$jobs' is not a positive number" >&2; exit 2; }

programs=(rt_exchange_stress_test exchange_stress_test test_daemon_rt test_daemon_cycle ops_control_server_test ops_control_protocol_test)
if [[ -n $only ]]; then
  IFS=, read -r -a wanted <<<"$only"
  for w in "${wanted[@]}"; do
    printf '%s\n' "${programs[@]}" | grep -qx -- "$w" || { echo "tsan.sh: unknown program '$w' (programs: ${programs[*]})" >&2; exit 2; }
  done
  programs=("${wanted[@]}")
fi

mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd -P)
if [[ $build == 1 ]]; then
  echo "==== tsan.sh: build in $build_dir ===="
  if ! cmake -S "$ROOT" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHDT_WERROR=ON \
        -DHDT_SANITIZERS=thread -DHDT_BUILD_BENCHMARKS=OFF >"$build_dir/tsan-configure.log" 2>&1; then
    cat "$build_dir/tsan-configure.log" >&2
    echo "tsan: 0 passed, 1 failed (cmake configure failed)"
    exit 1
  fi
  existing=()
  known=$(ninja -C "$build_dir" -t targets all 2>/dev/null | sed 's/:.*//')
  for p in "${programs[@]}"; do
    if grep -qx -- "$p" <<<"$known"; then existing+=("$p"); else echo "tsan.sh: $p is not in this tree, skipped"; fi
  done
  if ! cmake --build "$build_dir" -j "$jobs" --target "${existing[@]}"; then
    echo "tsan: 0 passed, 1 failed (build failed)"
    exit 1
  fi
fi

if [[ $run == 0 ]]; then
  echo "tsan.sh: built ${programs[*]} in $build_dir"
  exit 0
fi

export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=0:second_deadlock_stack=1:history_size=4}
passed=0 failed=0 rows=()
mkdir -p "$build_dir/tsan-logs"
for p in "${programs[@]}"; do
  exe=$build_dir/tests/$p
  [[ -x $exe ]] || continue
  log=$build_dir/tsan-logs/$p.log
  echo "==== tsan.sh: $p ===="
  t0=$(date +%s)
  set +e
  (cd "$build_dir/tests" && timeout 600 "$exe" --gtest_color=no) </dev/null >"$log" 2>&1
  rc=$?
  set -e
  dt=$(( $(date +%s) - t0 ))
  ok=$(sed -nE 's/^\[  PASSED  \] ([0-9]+) tests?\..*/\1/p' "$log" | tail -n 1)
  bad=$(sed -nE 's/^\[  FAILED  \] ([0-9]+) tests?, listed below:.*/\1/p' "$log" | tail -n 1)
  races=$(grep -c '^WARNING: ThreadSanitizer' "$log" || true)
  reports=$(grep -c '^SUMMARY: ThreadSanitizer' "$log" || true)
  ok=${ok:-0} bad=${bad:-0}
  passed=$((passed + ok)) failed=$((failed + bad))
  status=ok
  if [[ $reports -gt 0 ]]; then failed=$((failed + 1)); status="$reports TSan reports ($races races)"; fi
  if [[ $rc -eq 124 ]]; then failed=$((failed + 1)); status="timed out"; fi
  if [[ $rc -ne 0 && $bad -eq 0 && $reports -eq 0 && $rc -ne 124 ]]; then failed=$((failed + 1)); status="exit status $rc"; fi
  rows+=("$(printf '%-28s %4s passed %3s failed %5s s  %s' "$p" "$ok" "$bad" "$dt" "$status")")
  if [[ $status != ok || $bad -ne 0 ]]; then
    grep -E '^\[  FAILED  \]|^WARNING: ThreadSanitizer|^SUMMARY: ThreadSanitizer' "$log" | sort | uniq -c | head -n 20
    echo "(full log: $log)"
  fi
done

echo
echo "==== tsan.sh: summary (logs in $build_dir/tsan-logs) ===="
printf '%s\n' "${rows[@]}"
echo "tsan: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
