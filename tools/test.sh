#!/usr/bin/env bash
# test.sh — build hdtorque and run every test: the project's one test command (also run by .ci/run).
#
#   tools/test.sh [--no-asan] [--unit-only] [--build-dir DIR] [--jobs N]
#
# Phases (each timed):
#   deps       tools/install-deps.sh (installs missing Debian packages when run as root)
#   build      DIR (default build/): RelWithDebInfo, Ninja, -DHDT_WERROR=ON
#   unit       ctest -L unit in DIR
#   vcan       tools/vcan-run.sh DIR: vcan-labelled tests on real SocketCAN (natively, or under
#              user-mode Linux when this kernel has no CAN)
#   asan       DIR-asan: the same with -DHDT_SANITIZERS=address,undefined, -O1 -g1, benchmarks off;
#              unit tests, then vcan tests. AddressSanitizer cannot run under user-mode Linux, so
#              where the vcan tests need it they run from DIR-ubsan (undefined-behaviour sanitizer
#              only; just the vcan test programs and the tools in bin/ are built there).
#
#   --no-asan      skip the sanitizer builds
#   --unit-only    skip the vcan tests
#   --build-dir    main build directory (default: build/ in the repository)
#   --jobs N       parallel compile jobs (default 2)
#
# Ends with "hdtorque tests: N passed, M failed" and exits non-zero when anything failed.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"

asan=1 vcan=1 jobs=${HDT_JOBS:-2} build_dir=$ROOT/build
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-asan) asan=0 ;;
    --unit-only) vcan=0 ;;
    --build-dir) [[ $# -ge 2 ]] || { echo "test.sh: --build-dir needs a directory" >&2; exit 2; }
                 build_dir=$2; shift ;;
    --build-dir=*) build_dir=${1#*=} ;;
    --jobs) [[ $# -ge 2 ]] || { echo "test.sh: --jobs needs a number" >&2; exit 2; }
            jobs=$2; shift ;;
    -h|--help) sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "test.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "test.sh: --jobs '$jobs' is not a positive number" >&2; exit 2; }
mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd -P)
asan_dir=$build_dir-asan
# Sanitizer builds: -O1 (the usual choice for ASan: much faster to compile than -O2, tests still
# run at a useful speed) and line tables only (-g1: enough for symbolised reports).
SAN_FLAGS="-O1 -g1 -DNDEBUG"
ubsan_dir=$build_dir-ubsan

total_passed=0 total_failed=0 problems=() timings=()
now_s() { date +%s.%N; }
phase_start() { PHASE=$1; PHASE_T0=$(now_s); echo; echo "==== test.sh: $PHASE ===="; }
phase_end() {
  local dt
  dt=$(awk -v a="$PHASE_T0" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }')
  timings+=("$(printf '%-14s %8s s  %s' "$PHASE" "$dt" "$1")")
}
problem() { problems+=("$PHASE: $*"); }

# count_ctest LOG RC: add ctest's "N% tests passed, M tests failed out of T" to the totals.
count_ctest() {
  local log=$1 rc=$2 line failed total
  line=$(grep -E '[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -n 1 || true)
  if [[ -n $line ]]; then
    failed=$(sed -E 's/.* ([0-9]+) tests? failed out of ([0-9]+).*/\1/' <<<"$line")
    total=$(sed -E 's/.* ([0-9]+) tests? failed out of ([0-9]+).*/\2/' <<<"$line")
    total_passed=$((total_passed + total - failed))
    total_failed=$((total_failed + failed))
    [[ $failed -eq 0 ]] || problem "$failed of $total tests failed"
    if [[ $rc -ne 0 && $failed -eq 0 ]]; then problem "ctest exit status $rc"; fi
    phase_end "$((total - failed))/$total passed"
  elif grep -q 'No tests were found' "$log"; then
    phase_end "no tests"
  else
    problem "no test result (exit status $rc)"
    phase_end "FAILED (exit status $rc)"
  fi
}

configure_and_build() {  # configure_and_build DIR [cmake args...]
  local dir=$1; shift
  if ! cmake -S "$ROOT" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHDT_WERROR=ON -DHDT_BUILD_TESTS=ON "$@"; then
    problem "cmake configure failed"; return 1
  fi
  if ! cmake --build "$dir" -j "$jobs"; then
    problem "build failed"; return 1
  fi
}

run_unit() {  # run_unit DIR
  local dir=$1 log rc=0
  log=$dir/unit-tests.log
  set +e
  ctest --test-dir "$dir" -L unit --output-on-failure -j "$jobs" < /dev/null 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  set -e
  count_ctest "$log" "$rc"
}

run_vcan() {  # run_vcan DIR; returns 77 (nothing counted) when the build cannot run under UML
  local dir=$1 log rc=0
  log=$dir/vcan-tests.log
  set +e
  "$ROOT/tools/vcan-run.sh" "$dir" < /dev/null 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  set -e
  if [[ $rc -eq 77 ]]; then
    phase_end "AddressSanitizer cannot run under user-mode Linux"
    return 77
  fi
  count_ctest "$log" "$rc"
}

# What the vcan tests of DIR run (relative paths, from ctest's test list: test programs and build
# files given as arguments) and the programs in DIR/bin, as ninja targets.
vcan_targets_of() {
  local dir=$1
  ctest --test-dir "$dir" -N -L vcan --show-only=json-v1 2>/dev/null | /usr/bin/python3 -c '
import json, os, sys
root = os.path.realpath(sys.argv[1])
seen = set()
for t in json.load(sys.stdin).get("tests", []):
    # The program and every argument that is a file of this build (a test program, a tool).
    for arg in t.get("command") or []:
        path = os.path.realpath(arg)
        if path.startswith(root + "/") and os.path.isfile(path) and path not in seen:
            seen.add(path)
            print(os.path.relpath(path, root))
' "$dir"
  if [[ -d $dir/bin ]]; then
    (cd "$dir" && find bin -maxdepth 1 -type f -perm -u+x | sort)
  fi
}

T_START=$(now_s)
echo "test.sh: hdtorque at $ROOT ($(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo 'no git')), $(nproc) CPUs, jobs $jobs"

phase_start deps
if ! "$ROOT/tools/install-deps.sh"; then
  phase_end FAILED
  echo "test.sh: missing packages; see above" >&2
  exit 1
fi
phase_end ok

phase_start build
if configure_and_build "$build_dir" -DHDT_SANITIZERS= -DHDT_BUILD_BENCHMARKS=ON; then
  phase_end ok
  phase_start unit
  run_unit "$build_dir"
  if [[ $vcan == 1 ]]; then
    phase_start vcan
    run_vcan "$build_dir"
  fi
else
  phase_end FAILED
fi

if [[ $asan == 1 ]]; then
  phase_start asan-build
  if configure_and_build "$asan_dir" -DHDT_SANITIZERS=address,undefined -DHDT_BUILD_BENCHMARKS=OFF \
       "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$SAN_FLAGS"; then
    phase_end ok
    phase_start asan-unit
    ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0} run_unit "$asan_dir"
    if [[ $vcan == 1 ]]; then
      phase_start asan-vcan
      if ! run_vcan "$asan_dir"; then
        phase_start ubsan-build
        mapfile -t targets < <(vcan_targets_of "$asan_dir" | sort -u)
        if [[ ${#targets[@]} -eq 0 ]]; then
          phase_end "no vcan tests"
        elif cmake -S "$ROOT" -B "$ubsan_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHDT_WERROR=ON -DHDT_BUILD_TESTS=ON \
                   -DHDT_SANITIZERS=undefined -DHDT_BUILD_BENCHMARKS=OFF \
                   "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" \
             && cmake --build "$ubsan_dir" -j "$jobs" --target "${targets[@]}"; then
          phase_end "ok (${#targets[@]} targets)"
          phase_start ubsan-vcan
          run_vcan "$ubsan_dir" || true
        else
          problem "build failed"
          phase_end FAILED
        fi
      fi
    fi
  else
    phase_end FAILED
  fi
fi

echo
echo "==== test.sh: summary ===="
printf '%s\n' "${timings[@]}"
printf '%-14s %8s s\n' total "$(awk -v a="$T_START" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }')"
if [[ ${#problems[@]} -gt 0 ]]; then
  echo "problems:"
  printf '  %s\n' "${problems[@]}"
fi
echo "hdtorque tests: $total_passed passed, $total_failed failed"
[[ ${#problems[@]} -eq 0 ]]
