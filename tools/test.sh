#!/usr/bin/env bash
# test.sh — build hdtorque and run every test: the project's one test command (also run by .ci/run).
#
#   tools/test.sh [--no-asan] [--no-fuzz] [--no-tsan] [--no-rtsan] [--unit-only] [--serial]
#                 [--fuzz-seconds N] [--build-dir DIR] [--jobs N]
#
# Phases (each timed; the summary table at the end gives every phase's wall time):
#   deps         tools/install-deps.sh (installs missing Debian packages when run as root)
#   lint         tools/lint.sh: the naming rules of docs/style.md (clang-tidy on one unit of every
#                header and on the .cpp files changed since the merge base with main; seconds)
#   build        DIR (default build/): gcc, RelWithDebInfo at -O2 -g1, Ninja, -DHDT_WERROR=ON,
#                benchmarks on
#   unit         ctest -L unit in DIR
#   vcan         tools/vcan-run.sh DIR: vcan-labelled tests on real SocketCAN (natively, or under
#                user-mode Linux when this kernel has no CAN). Runs in the background, beside the
#                next build (it needs one CPU; the compile gets the rest), unless --serial.
#   asan-build   DIR-asan: clang, -DHDT_SANITIZERS=address,undefined, -O1 -g1, every library also
#                instrumented for libFuzzer (-fsanitize=fuzzer-no-link); the tests and the
#                libFuzzer programs (HDT_BUILD_FUZZERS) from one set of objects
#   asan-unit    ctest -L unit in DIR-asan (includes the replay of every fuzz corpus/regression input)
#   asan-vcan    the vcan tests of DIR-asan where the kernel has CAN. AddressSanitizer cannot run
#                under user-mode Linux; there ubsan-build and ubsan-vcan take over:
#   ubsan-build  DIR-ubsan: gcc, -DHDT_SANITIZERS=undefined, -O1 -g1; only the vcan test programs
#                and the programs in bin/
#   ubsan-vcan   tools/vcan-run.sh DIR-ubsan (in the background, like vcan), without the
#                real-systemd restart test, four of the five identification plants and the
#                end-to-end commissioning test (they run once, in vcan)
#   fuzz         tools/fuzz.sh --no-build on DIR-asan: every libFuzzer target for --fuzz-seconds,
#                starting from its corpus and regression inputs (one target = one test)
#   tsan-build   DIR-tsan: gcc, -DHDT_SANITIZERS=thread; only the programs tools/tsan.sh runs
#   tsan         tools/tsan.sh --no-build on DIR-tsan, no suppressions (one gtest test = one test;
#                a program with ThreadSanitizer reports adds a failure)
#   rtsan-build  DIR-rtsan: clang-22, -DHDT_SANITIZERS=realtime, -O1 -g1; only the programs
#                tools/rtsan.sh runs (the whole-cycle test and the unit tests of the RT code)
#   rtsan        tools/rtsan.sh --no-build on DIR-rtsan: RealtimeSanitizer stops a program at the
#                first allocation, lock or blocking call inside an HDT_NONBLOCKING function (one
#                gtest test = one test; a program stopped by a report adds a failure)
#
#   walk         tools/newcomer-walk.sh on DIR: the README and commissioning steps a newcomer runs
#                (demo, example clients, identify/design without hardware), each checked. Under
#                user-mode Linux it runs in the background beside tsan-build/rtsan (its own guest,
#                its own bus vcan_walk); with a native vcan kernel, or --serial, after the vcan runs
#
#   --no-asan          skip the sanitizer builds asan-build/ubsan-build and what runs from them
#                      (so also the fuzzing)
#   --no-fuzz          skip the fuzz phase (the corpus replay tests still run in unit/asan-unit)
#   --no-tsan          skip tsan-build and tsan
#   --no-rtsan         skip rtsan-build and rtsan
#   --unit-only        skip the vcan tests (vcan, asan-vcan, ubsan-build, ubsan-vcan) and walk
#   --no-walk          skip the walk phase
#   --serial           run the vcan phases in the foreground, one phase at a time (slower; phase
#                      times then do not overlap)
#   --fuzz-seconds N   fuzzing time per target (default 8, or HDT_FUZZ_SECONDS)
#   --build-dir DIR    main build directory (default: build/ in the repository); the others are
#                      DIR-asan, DIR-ubsan, DIR-tsan, DIR-rtsan
#   --jobs N           parallel compile jobs (default 2, or HDT_JOBS)
#
# Ends with "hdtorque tests: N passed, M failed" and exits non-zero when anything failed (a build,
# a test, a fuzz target, a ThreadSanitizer or RealtimeSanitizer report).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"

asan=1 fuzz=1 tsan=1 rtsan=1 vcan=1 walk=1 serial=0 jobs=${HDT_JOBS:-2} build_dir=$ROOT/build
fuzz_seconds=${HDT_FUZZ_SECONDS:-8}
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-asan) asan=0 ;;
    --no-fuzz) fuzz=0 ;;
    --no-tsan) tsan=0 ;;
    --no-rtsan) rtsan=0 ;;
    --unit-only) vcan=0 walk=0 ;;
    --no-walk) walk=0 ;;
    --serial) serial=1 ;;
    --fuzz-seconds) [[ $# -ge 2 ]] || { echo "test.sh: --fuzz-seconds needs a number" >&2; exit 2; }
                    fuzz_seconds=$2; shift ;;
    --fuzz-seconds=*) fuzz_seconds=${1#*=} ;;
    --build-dir) [[ $# -ge 2 ]] || { echo "test.sh: --build-dir needs a directory" >&2; exit 2; }
                 build_dir=$2; shift ;;
    --build-dir=*) build_dir=${1#*=} ;;
    --jobs) [[ $# -ge 2 ]] || { echo "test.sh: --jobs needs a number" >&2; exit 2; }
            jobs=$2; shift ;;
    --jobs=*) jobs=${1#*=} ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "test.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "test.sh: --jobs '$jobs' is not a positive number" >&2; exit 2; }
[[ $fuzz_seconds =~ ^[1-9][0-9]*$ ]] ||
  { echo "test.sh: --fuzz-seconds '$fuzz_seconds' is not a positive number" >&2; exit 2; }
mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd -P)
asan_dir=$build_dir-asan ubsan_dir=$build_dir-ubsan tsan_dir=$build_dir-tsan rtsan_dir=$build_dir-rtsan
# A vcan run shares the CPUs with a build: allow it more than vcan-run.sh's default of 900 s.
export HDT_VCAN_TIMEOUT=${HDT_VCAN_TIMEOUT:-1800}
# Sanitizer builds: -O1 (the usual choice for ASan: much faster to compile than -O2, tests still
# run at a useful speed) and line tables only (-g1: enough for symbolised reports).
SAN_FLAGS="-O1 -g1 -DNDEBUG"
CLANG=${HDT_CLANG:-clang} CLANGXX=${HDT_CLANGXX:-clang++}

total_passed=0 total_failed=0 problems=() timings=()
now_s() { date +%s.%N; }
phase_start() { PHASE=$1; PHASE_T0=$(now_s); echo; echo "==== test.sh: $PHASE ===="; }
phase_end() {  # phase_end RESULT [END_TIME]
  local dt
  dt=$(awk -v a="$PHASE_T0" -v b="${2:-$(now_s)}" 'BEGIN { printf "%.1f", b - a }')
  timings+=("$(printf '%-12s %8s s  %s' "$PHASE" "$dt" "$1")")
}
problem() { problems+=("$PHASE: $*"); }

# count_ctest LOG RC [END_TIME]: add ctest's "N% tests passed, M tests failed out of T" to the totals.
count_ctest() {
  local log=$1 rc=$2 t1=${3:-} line failed total
  line=$(grep -E '[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -n 1 || true)
  if [[ -n $line ]]; then
    failed=$(sed -E 's/.* ([0-9]+) tests? failed out of ([0-9]+).*/\1/' <<<"$line")
    total=$(sed -E 's/.* ([0-9]+) tests? failed out of ([0-9]+).*/\2/' <<<"$line")
    total_passed=$((total_passed + total - failed))
    total_failed=$((total_failed + failed))
    [[ $failed -eq 0 ]] || problem "$failed of $total tests failed"
    if [[ $rc -ne 0 && $failed -eq 0 ]]; then problem "ctest exit status $rc"; fi
    phase_end "$((total - failed))/$total passed" "$t1"
  elif grep -q 'No tests were found' "$log"; then
    phase_end "no tests" "$t1"
  else
    problem "no test result (exit status $rc)"
    phase_end "FAILED (exit status $rc)" "$t1"
  fi
}

# count_summary LOG RC WORD [END_TIME]: the same for tools/fuzz.sh's "fuzz: N passed, M failed" and
# tools/tsan.sh's "tsan: N passed, M failed" (and tools/rtsan.sh's "rtsan: ...").
count_summary() {
  local log=$1 rc=$2 word=$3 t1=${4:-} line passed failed
  line=$(grep -E "^$word: [0-9]+ passed, [0-9]+ failed" "$log" | tail -n 1 || true)
  if [[ -n $line ]]; then
    passed=$(sed -E "s/^$word: ([0-9]+) passed, ([0-9]+) failed.*/\1/" <<<"$line")
    failed=$(sed -E "s/^$word: ([0-9]+) passed, ([0-9]+) failed.*/\2/" <<<"$line")
    total_passed=$((total_passed + passed))
    total_failed=$((total_failed + failed))
    [[ $failed -eq 0 ]] || problem "$failed of $((passed + failed)) failed"
    if [[ $rc -ne 0 && $failed -eq 0 ]]; then problem "exit status $rc"; fi
    phase_end "$passed/$((passed + failed)) passed" "$t1"
  else
    problem "no result (exit status $rc)"
    total_failed=$((total_failed + 1))
    phase_end "FAILED (exit status $rc)" "$t1"
  fi
}

configure() {  # configure DIR [cmake args...]
  local dir=$1; shift
  cmake -S "$ROOT" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHDT_WERROR=ON -DHDT_BUILD_TESTS=ON "$@" ||
    { problem "cmake configure failed"; return 1; }
}
build() {  # build DIR [targets...]
  local dir=$1; shift
  local targets=()
  [[ $# -eq 0 ]] || targets=(--target "$@")
  cmake --build "$dir" -j "$jobs" "${targets[@]}" || { problem "build failed"; return 1; }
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

# vcan runs, in the background (one at a time) unless --serial. vcan_start PHASE DIR starts one;
# vcan_wait prints its output and counts it. vcan_wait returns 77 (nothing counted) when the build
# cannot run under user-mode Linux (AddressSanitizer).
bg_pid="" bg_phase="" bg_dir="" bg_t0=""
vcan_start() {  # vcan_start PHASE DIR [extra ctest args...]
  bg_phase=$1 bg_dir=$2 bg_t0=$(now_s)
  local extra=("${@:3}")
  rm -f "$bg_dir/vcan-tests.log" "$bg_dir/vcan-tests.rc" "$bg_dir/vcan-tests.t1"
  (
    set +e
    if [[ ${#extra[@]} -gt 0 ]]; then
      "$ROOT/tools/vcan-run.sh" "$bg_dir" -- "${extra[@]}" < /dev/null > "$bg_dir/vcan-tests.log" 2>&1
    else
      "$ROOT/tools/vcan-run.sh" "$bg_dir" < /dev/null > "$bg_dir/vcan-tests.log" 2>&1
    fi
    echo $? > "$bg_dir/vcan-tests.rc"
    now_s > "$bg_dir/vcan-tests.t1"
  ) &
  bg_pid=$!
  echo
  if [[ $serial == 1 ]]; then
    echo "==== test.sh: $bg_phase ===="
  else
    echo "==== test.sh: $bg_phase started in the background (output when it ends; $bg_dir/vcan-tests.log) ===="
  fi
}
vcan_wait() {
  [[ -n $bg_pid ]] || return 0
  local rc t1
  wait "$bg_pid" || true
  bg_pid=""
  rc=$(cat "$bg_dir/vcan-tests.rc" 2>/dev/null || echo 125)
  t1=$(cat "$bg_dir/vcan-tests.t1" 2>/dev/null || now_s)
  PHASE=$bg_phase PHASE_T0=$bg_t0
  echo
  echo "==== test.sh: $bg_phase (output) ===="
  cat "$bg_dir/vcan-tests.log"
  if [[ $rc -eq 77 ]]; then
    phase_end "AddressSanitizer cannot run under user-mode Linux" "$t1"
    return 77
  fi
  count_ctest "$bg_dir/vcan-tests.log" "$rc" "$t1"
}
vcan_phase() {  # vcan_phase PHASE DIR [extra ctest args...]: start; wait at once when --serial
  vcan_start "$@"
  if [[ $serial == 1 ]]; then vcan_wait; else return 0; fi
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

run_tool() {  # run_tool LOG WORD cmd...: run a tool that ends with "WORD: N passed, M failed"; count it
  local log=$1 word=$2 rc; shift 2
  set +e
  "$@" < /dev/null 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  set -e
  count_summary "$log" "$rc" "$word"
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

phase_start lint
set +e
"$ROOT/tools/lint.sh" --build-dir "$build_dir" --jobs "$jobs" < /dev/null 2>&1 | tee "$build_dir/lint.log"
lint_rc=${PIPESTATUS[0]}
set -e
count_summary "$build_dir/lint.log" "$lint_rc" lint

phase_start build
# -g1 (line tables only): backtraces and sanitizer reports still name file and line, and the
# build takes about a third less time than with full debug information.
MAIN_FLAGS="-O2 -g1 -DNDEBUG"
if configure "$build_dir" -DHDT_SANITIZERS= -DHDT_BUILD_BENCHMARKS=ON \
     "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$MAIN_FLAGS" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$MAIN_FLAGS" &&
   build "$build_dir"; then
  phase_end ok
  phase_start unit
  run_unit "$build_dir"
  [[ $vcan == 1 ]] && vcan_phase vcan "$build_dir"
else
  phase_end FAILED
fi

asan_ok=0
if [[ $asan == 1 ]]; then
  phase_start asan-build
  # One clang build for the unit tests under ASan+UBSan and for the libFuzzer programs: the same
  # objects serve both (fuzzer-no-link only adds coverage counters; -fsanitize=fuzzer, which brings
  # libFuzzer's main, is linked into the fuzz_* programs alone).
  if configure "$asan_dir" -DCMAKE_C_COMPILER="$CLANG" -DCMAKE_CXX_COMPILER="$CLANGXX" \
       -DHDT_SANITIZERS=address,undefined -DHDT_BUILD_BENCHMARKS=OFF -DHDT_BUILD_FUZZERS=ON \
       "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" \
       -DCMAKE_C_FLAGS=-fsanitize=fuzzer-no-link -DCMAKE_CXX_FLAGS=-fsanitize=fuzzer-no-link \
     && build "$asan_dir"; then
    phase_end ok
    asan_ok=1
    phase_start asan-unit
    ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0} run_unit "$asan_dir"
  else
    phase_end FAILED
  fi
fi

# Whether the vcan tests will run under user-mode Linux (as tools/vcan-run.sh decides: a kernel
# without SocketCAN) — where an AddressSanitizer build cannot run.
under_uml() {
  case "${HDT_VCAN_MODE:-auto}" in
    uml) return 0 ;;
    native) return 1 ;;
  esac
  ! /usr/bin/python3 -c 'import socket; socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()' \
    2>/dev/null
}

if [[ $asan == 1 && $vcan == 1 && $asan_ok == 1 ]]; then
  if ! under_uml; then
    vcan_wait || true
    vcan_phase asan-vcan "$asan_dir"
  else
    phase_start asan-vcan
    phase_end "skipped: AddressSanitizer cannot run under user-mode Linux (docs/testing.md)"
    phase_start ubsan-build
    mapfile -t targets < <(vcan_targets_of "$asan_dir" | sort -u)
    if [[ ${#targets[@]} -eq 0 ]]; then
      phase_end "no vcan tests"
    elif configure "$ubsan_dir" -DHDT_SANITIZERS=undefined -DHDT_BUILD_BENCHMARKS=OFF \
               "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$SAN_FLAGS" \
         && build "$ubsan_dir" "${targets[@]}"; then
      phase_end "ok (${#targets[@]} targets)"
      vcan_wait || true
      # Run once, in the vcan phase of the main build: the real-systemd restart test (minutes of
      # systemd and UML time, no code of ours beyond what the other vcan tests run), four of the
      # five identification plants (the same code as resonance_07 with other plant parameters,
      # about 100 s of UML time each) and the end-to-end commissioning test (identify, re-design,
      # two AFC runs: the code of the identification and daemon tests run here).
      vcan_phase ubsan-vcan "$ubsan_dir" \
        -E 'MasterRestartSystemd|IdentifyPlant\..*/(resonance_13|damping_05|damping_20|dc_gain_08)|^Commissioning\.'
    else
      phase_end FAILED
    fi
  fi
fi

if [[ $asan == 1 && $fuzz == 1 ]]; then
  phase_start fuzz
  if [[ $asan_ok == 1 ]]; then
    run_tool "$asan_dir/fuzz-summary.log" fuzz \
      "$ROOT/tools/fuzz.sh" --no-build --build-dir "$asan_dir" --seconds "$fuzz_seconds"
  else
    problem "not run: asan-build failed"
    total_failed=$((total_failed + 1))
    phase_end FAILED
  fi
fi

# The newcomer walk (tools/newcomer-walk.sh): in the background under user-mode Linux (a guest of
# its own); otherwise after the vcan runs, which share the host's bus names and /tmp with it.
walk_pid="" walk_t0="" walk_log=$build_dir/newcomer-walk.log
walk_start() {
  walk_t0=$(now_s)
  rm -f "$build_dir/newcomer-walk.rc" "$build_dir/newcomer-walk.t1"
  (
    "$ROOT/tools/newcomer-walk.sh" --build-dir "$build_dir" --out "$build_dir/newcomer-walk" < /dev/null > "$walk_log" 2>&1
    echo $? > "$build_dir/newcomer-walk.rc"
    now_s > "$build_dir/newcomer-walk.t1"
  ) &
  walk_pid=$!
  echo "==== test.sh: walk started in the background (output when it ends; $walk_log) ===="
}
walk_wait() {
  [[ -n $walk_pid ]] || return 0
  wait "$walk_pid" || true
  walk_pid=""
  PHASE=walk PHASE_T0=$walk_t0
  echo
  echo "==== test.sh: walk (output) ===="
  cat "$walk_log"
  count_summary "$walk_log" "$(cat "$build_dir/newcomer-walk.rc" 2>/dev/null || echo 125)" newcomer-walk \
    "$(cat "$build_dir/newcomer-walk.t1" 2>/dev/null || now_s)"
}
walk_bg=0
if [[ $walk == 1 && $serial == 0 ]] && under_uml && [[ -x $build_dir/bin/hdtorqued ]]; then
  walk_bg=1
  walk_start
fi

if [[ $tsan == 1 ]]; then
  phase_start tsan-build
  mkdir -p "$tsan_dir"
  set +e
  "$ROOT/tools/tsan.sh" --build-only --build-dir "$tsan_dir" --jobs "$jobs" < /dev/null 2>&1 |
    tee "$tsan_dir/tsan-build.log"
  rc=${PIPESTATUS[0]}
  set -e
  if [[ $rc -eq 0 ]]; then
    phase_end ok
    phase_start tsan
    run_tool "$tsan_dir/tsan-summary.log" tsan "$ROOT/tools/tsan.sh" --no-build --build-dir "$tsan_dir"
  else
    problem "build failed"
    total_failed=$((total_failed + 1))
    phase_end FAILED
  fi
fi

if [[ $rtsan == 1 ]]; then
  phase_start rtsan-build
  mkdir -p "$rtsan_dir"
  set +e
  "$ROOT/tools/rtsan.sh" --build-only --build-dir "$rtsan_dir" --jobs "$jobs" < /dev/null 2>&1 |
    tee "$rtsan_dir/rtsan-build.log"
  rc=${PIPESTATUS[0]}
  set -e
  if [[ $rc -eq 0 ]]; then
    phase_end ok
    phase_start rtsan
    run_tool "$rtsan_dir/rtsan-summary.log" rtsan "$ROOT/tools/rtsan.sh" --no-build --build-dir "$rtsan_dir"
  else
    problem "build failed"
    total_failed=$((total_failed + 1))
    phase_end FAILED
  fi
fi

vcan_wait || true
if [[ $walk_bg == 1 ]]; then
  walk_wait
elif [[ $walk == 1 ]]; then
  phase_start walk
  run_tool "$walk_log" newcomer-walk "$ROOT/tools/newcomer-walk.sh" --build-dir "$build_dir" --out "$build_dir/newcomer-walk"
fi

echo
echo "==== test.sh: summary ===="
printf '%s\n' "${timings[@]}"
printf '%-12s %8s s\n' total "$(awk -v a="$T_START" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }')"
if [[ $serial == 0 && $vcan == 1 ]]; then
  echo "(the vcan phases ran in the background, beside the phases after them: their times overlap)"
fi
if [[ ${#problems[@]} -gt 0 ]]; then
  echo "problems:"
  printf '  %s\n' "${problems[@]}"
fi
echo "hdtorque tests: $total_passed passed, $total_failed failed"
[[ ${#problems[@]} -eq 0 ]]
