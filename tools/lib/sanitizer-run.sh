# tools/lib/sanitizer-run.sh — the part tools/tsan.sh and tools/rtsan.sh share: options, the choice
# of programs, the configure and build of a sanitizer tree, the run of each test program and the
# summary line. Sourced (not run) by those scripts, which set before sourcing:
#   SAN_TOOL      name in messages and logs ("tsan" → "tsan.sh: ...", DIR/tsan-logs, "tsan: N passed, M failed")
#   build_dir     the default build directory
#   programs      the array of test programs (gtest executables in DIR/tests)
# and define, before calling san_run_programs:
#   san_count_reports LOG   sets `reports` (the number of sanitizer reports in LOG) and
#                           `report_status` (the status text of a program with reports)
#   san_show_failure LOG    prints the lines of LOG worth seeing when a program failed
# Functions:
#   san_parse_args "$@"      --build-dir DIR, --jobs N, --no-build, --build-only, --only a,b, --help
#                            (the script's header comment); sets build_dir jobs build run only; exit 2 on misuse
#   san_select_programs      narrows `programs` to --only (exit 2 on an unknown name); makes build_dir
#   san_configure SANITIZER [cmake args]   RelWithDebInfo, -DHDT_WERROR=ON, -DHDT_SANITIZERS=SANITIZER,
#                            benchmarks off; on failure prints the log and "TOOL: 0 passed, 1 failed ..." (exit 1)
#   san_build TARGET...      builds the targets (exit 1 with the summary line on failure)
#   san_run_programs WIDTH MISSING   runs each program (600 s each, DIR/TOOL-logs/PROGRAM.log), prints
#                            a row each (name padded to WIDTH), the summary line, and returns 0 only
#                            when nothing failed; MISSING is "skip" or "fail" for a program not built
# shellcheck shell=bash

jobs=${HDT_JOBS:-2} build=1 run=1 only=""

san_parse_args() {
  local me="$SAN_TOOL.sh"
  while [[ $# -gt 0 ]]; do
    case "$1" in
      --build-dir) [[ $# -ge 2 ]] || { echo "$me: --build-dir needs a directory" >&2; exit 2; }; build_dir=$2; shift ;;
      --build-dir=*) build_dir=${1#*=} ;;
      --jobs) [[ $# -ge 2 ]] || { echo "$me: --jobs needs a number" >&2; exit 2; }; jobs=$2; shift ;;
      --jobs=*) jobs=${1#*=} ;;
      --no-build) build=0 ;;
      --build-only) run=0 ;;
      --only) [[ $# -ge 2 ]] || { echo "$me: --only needs a list" >&2; exit 2; }; only=$2; shift ;;
      --only=*) only=${1#*=} ;;
      -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
      *) echo "$me: unknown option '$1' (try --help)" >&2; exit 2 ;;
    esac
    shift
  done
  [[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "$me: --jobs '$jobs' is not a positive number" >&2; exit 2; }
}

san_select_programs() {
  local w wanted
  if [[ -n $only ]]; then
    IFS=, read -r -a wanted <<<"$only"
    for w in "${wanted[@]}"; do
      printf '%s\n' "${programs[@]}" | grep -qx -- "$w" ||
        { echo "$SAN_TOOL.sh: unknown program '$w' (programs: ${programs[*]})" >&2; exit 2; }
    done
    programs=("${wanted[@]}")
  fi
  mkdir -p "$build_dir"
  build_dir=$(cd "$build_dir" && pwd -P)
}

san_configure() {
  local sanitizer=$1 log="$build_dir/$SAN_TOOL-configure.log"
  shift
  if ! cmake -S "$ROOT" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHDT_WERROR=ON "$@" \
        "-DHDT_SANITIZERS=$sanitizer" -DHDT_BUILD_BENCHMARKS=OFF >"$log" 2>&1; then
    cat "$log" >&2
    echo "$SAN_TOOL: 0 passed, 1 failed (cmake configure failed)"
    exit 1
  fi
}

san_build() {
  if ! cmake --build "$build_dir" -j "$jobs" --target "$@"; then
    echo "$SAN_TOOL: 0 passed, 1 failed (build failed)"
    exit 1
  fi
}

san_run_programs() {
  local width=$1 missing=$2 p exe log t0 rc dt ok bad status
  passed=0 failed=0 rows=()
  mkdir -p "$build_dir/$SAN_TOOL-logs"
  for p in "${programs[@]}"; do
    exe=$build_dir/tests/$p
    if [[ ! -x $exe ]]; then
      [[ $missing == skip ]] && continue
      failed=$((failed + 1))
      rows+=("$(printf "%-${width}s not built" "$p")")
      continue
    fi
    log=$build_dir/$SAN_TOOL-logs/$p.log
    echo "==== $SAN_TOOL.sh: $p ===="
    t0=$(date +%s)
    set +e
    (cd "$build_dir/tests" && timeout 600 "$exe" --gtest_color=no) </dev/null >"$log" 2>&1
    rc=$?
    set -e
    dt=$(( $(date +%s) - t0 ))
    ok=$(sed -nE 's/^\[  PASSED  \] ([0-9]+) tests?\..*/\1/p' "$log" | tail -n 1)
    bad=$(sed -nE 's/^\[  FAILED  \] ([0-9]+) tests?, listed below:.*/\1/p' "$log" | tail -n 1)
    san_count_reports "$log"
    ok=${ok:-0} bad=${bad:-0}
    passed=$((passed + ok)) failed=$((failed + bad))
    status=ok
    if [[ $reports -gt 0 ]]; then failed=$((failed + 1)); status=$report_status; fi
    if [[ $rc -eq 124 ]]; then failed=$((failed + 1)); status="timed out"; fi
    if [[ $rc -ne 0 && $bad -eq 0 && $reports -eq 0 && $rc -ne 124 ]]; then failed=$((failed + 1)); status="exit status $rc"; fi
    rows+=("$(printf "%-${width}s %4s passed %3s failed %5s s  %s" "$p" "$ok" "$bad" "$dt" "$status")")
    if [[ $status != ok || $bad -ne 0 ]]; then
      san_show_failure "$log"
      echo "(full log: $log)"
    fi
  done

  echo
  echo "==== $SAN_TOOL.sh: summary (logs in $build_dir/$SAN_TOOL-logs) ===="
  printf '%s\n' "${rows[@]}"
  echo "$SAN_TOOL: $passed passed, $failed failed"
  [[ $failed -eq 0 ]]
}
