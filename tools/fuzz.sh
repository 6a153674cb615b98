#!/usr/bin/env bash
# fuzz.sh — build hdtorque's libFuzzer targets (tests/fuzz) with clang, AddressSanitizer and
# UndefinedBehaviorSanitizer, and run each for a bounded time over its corpus and regression inputs.
#
#   tools/fuzz.sh [--seconds N] [--only a,b,...] [--build-dir DIR] [--jobs N] [--merge] [--no-build]
#
#   --seconds N    fuzzing time per target (default 20; tools/test.sh, so CI, uses 8)
#   --only LIST    comma-separated targets (default: all, see tests/fuzz/CMakeLists.txt)
#   --build-dir    clang build directory (default: build-fuzz/ in the repository)
#   --jobs N       parallel compile jobs (default 2)
#   --merge        afterwards, add the new inputs that increase coverage to tests/fuzz/corpus/<target>/
#                  (minimised with libFuzzer's -merge=1; commit them to keep the coverage for replay)
#   --no-build     run the binaries already in the build directory (tools/test.sh: its clang
#                  ASan+UBSan build, which also builds the fuzz_* programs)
#
# New inputs found during a run go to DIR/fuzz-work/<target>/, never into the source tree (unless
# --merge). A crash, a sanitizer report, a violated property (FUZZ_CHECK), a timeout (> 10 s for one
# input) or an out-of-memory (> 2 GB) fails the target; its input is saved as
# DIR/fuzz-artifacts/<target>/crash-... and printed. To keep it, fix the bug and copy the input to
# tests/fuzz/regressions/<target>/ — the replay tests (ctest -R fuzz_replay) run it on every build.
#
# Prints one line per target (executions, executions per second, corpus size) and finally
# "fuzz: N passed, M failed". Exit status: 0 all passed, 1 a target failed or the build failed,
# 2 usage, 77 clang or its libFuzzer runtime is not installed (apt-get install clang libclang-rt-14-dev).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
seconds=${HDT_FUZZ_SECONDS:-20} only="" build_dir=$ROOT/build-fuzz jobs=${HDT_JOBS:-2} merge=0 build=1
usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) [[ $# -ge 2 ]] || { echo "fuzz.sh: --seconds needs a number" >&2; exit 2; }; seconds=$2; shift ;;
    --seconds=*) seconds=${1#*=} ;;
    --only) [[ $# -ge 2 ]] || { echo "fuzz.sh: --only needs a list" >&2; exit 2; }; only=$2; shift ;;
    --only=*) only=${1#*=} ;;
    --build-dir) [[ $# -ge 2 ]] || { echo "fuzz.sh: --build-dir needs a directory" >&2; exit 2; }; build_dir=$2; shift ;;
    --build-dir=*) build_dir=${1#*=} ;;
    --jobs) [[ $# -ge 2 ]] || { echo "fuzz.sh: --jobs needs a number" >&2; exit 2; }; jobs=$2; shift ;;
    --merge) merge=1 ;;
    --no-build) build=0 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "fuzz.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ $seconds =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: --seconds '$seconds' is not a positive number" >&2; exit 2; }
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: --jobs '$jobs' is not a positive number" >&2; exit 2; }

# The targets, from the one list in tests/fuzz/CMakeLists.txt.
mapfile -t all_targets < <(sed -n '/^set(HDT_FUZZ_TARGETS/,/)/p' "$ROOT/tests/fuzz/CMakeLists.txt" |
                           sed -e 's/set(HDT_FUZZ_TARGETS//' -e 's/)//' | tr ' ' '\n' | sed '/^$/d')
targets=("${all_targets[@]}")
if [[ -n $only ]]; then
  IFS=, read -r -a targets <<<"$only"
  for t in "${targets[@]}"; do
    printf '%s\n' "${all_targets[@]}" | grep -qx -- "$t" ||
      { echo "fuzz.sh: unknown target '$t' (targets: ${all_targets[*]})" >&2; exit 2; }
  done
fi

CLANG=${HDT_FUZZ_CC:-clang} CLANGXX=${HDT_FUZZ_CXX:-clang++}
if ! command -v "$CLANGXX" >/dev/null 2>&1; then
  echo "fuzz.sh: $CLANGXX not found; install clang and libclang-rt-14-dev (tools/install-deps.sh as root)" >&2
  echo "fuzz: 0 passed, 0 failed (skipped: no clang)"
  exit 77
fi
probe=$(mktemp -d)
trap 'rm -rf "$probe"' EXIT
printf '#include <cstdint>\n#include <cstddef>\nextern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }\n' >"$probe/p.cpp"
if ! "$CLANGXX" -fsanitize=fuzzer,address,undefined "$probe/p.cpp" -o "$probe/p" 2>"$probe/err"; then
  cat "$probe/err" >&2
  echo "fuzz.sh: $CLANGXX cannot link -fsanitize=fuzzer; install libclang-rt-14-dev" >&2
  echo "fuzz: 0 passed, 0 failed (skipped: no libFuzzer runtime)"
  exit 77
fi

mkdir -p "$build_dir"
build_dir=$(cd "$build_dir" && pwd -P)
if [[ $build == 1 ]]; then
  echo "==== fuzz.sh: build (${targets[*]}) in $build_dir ===="
  t0=$(date +%s)
  # Every library is instrumented for coverage (fuzzer-no-link) and sanitized; only the fuzz_* programs
  # link libFuzzer's main. Debug with -O1: assertions stay on, speed is reasonable.
  if ! cmake -S "$ROOT" -B "$build_dir" -G Ninja -DCMAKE_C_COMPILER="$CLANG" -DCMAKE_CXX_COMPILER="$CLANGXX" \
        -DCMAKE_BUILD_TYPE=Debug -DCMAKE_C_FLAGS_DEBUG="-O1 -g" -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
        -DCMAKE_C_FLAGS="-fsanitize=fuzzer-no-link" -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link" \
        -DHDT_SANITIZERS=address,undefined -DHDT_BUILD_FUZZERS=ON -DHDT_BUILD_TESTS=OFF \
        -DHDT_BUILD_BENCHMARKS=OFF -DHDT_WERROR=OFF >"$build_dir/fuzz-configure.log" 2>&1; then
    cat "$build_dir/fuzz-configure.log" >&2
    echo "fuzz: 0 passed, ${#targets[@]} failed (cmake configure failed)"
    exit 1
  fi
  if ! cmake --build "$build_dir" -j "$jobs" --target "${targets[@]/#/fuzz_}"; then
    echo "fuzz: 0 passed, ${#targets[@]} failed (build failed)"
    exit 1
  fi
  echo "fuzz.sh: build took $(( $(date +%s) - t0 )) s"
fi

export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=1:handle_abort=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
passed=0 failed=0 rows=() failures=()
for t in "${targets[@]}"; do
  bin=$build_dir/bin/fuzz/fuzz_$t
  work=$build_dir/fuzz-work/$t
  art=$build_dir/fuzz-artifacts/$t
  log=$build_dir/fuzz-logs/$t.log
  mkdir -p "$work" "$art" "$(dirname "$log")"
  if [[ ! -x $bin ]]; then
    failed=$((failed + 1)); rows+=("$(printf '%-16s %s' "$t" "NOT BUILT ($bin)")"); continue
  fi
  dirs=("$work")
  for d in "$ROOT/tests/fuzz/corpus/$t" "$ROOT/tests/fuzz/regressions/$t"; do [[ -d $d ]] && dirs+=("$d"); done
  args=(-max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -use_value_profile=1
        -artifact_prefix="$art/")
  [[ -f $ROOT/tests/fuzz/dict/$t.dict ]] && args+=(-dict="$ROOT/tests/fuzz/dict/$t.dict")
  echo "==== fuzz.sh: $t (${seconds} s) ===="
  set +e
  "$bin" "${args[@]}" "${dirs[@]}" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -E '^stat::number_of_executed_units:' "$log" | tail -n 1 | awk '{print $2}')
  rate=$(grep -E '^stat::average_exec_per_sec:' "$log" | tail -n 1 | awk '{print $2}')
  cov=$(grep -Eo 'cov: [0-9]+' "$log" | tail -n 1 | awk '{print $2}')
  corpus=$(find "${dirs[@]}" -type f ! -name '.*' | wc -l)
  if [[ $rc -eq 0 ]]; then
    passed=$((passed + 1))
    rows+=("$(printf '%-16s %-6s %10s execs %8s/s  cov %5s  corpus %5s' "$t" ok "${execs:-?}" "${rate:-?}" "${cov:-?}" "$corpus")")
  else
    failed=$((failed + 1))
    artifact=$(grep -Eo "Test unit written to [^ ]+" "$log" | tail -n 1 | sed 's/Test unit written to //')
    rows+=("$(printf '%-16s %-6s %10s execs (exit %s) input: %s' "$t" FAILED "${execs:-?}" "$rc" "${artifact:-see $log}")")
    failures+=("$t")
    echo "---- $t failed (exit $rc); last lines of $log:"
    grep -v '^#' "$log" | tail -n 40
  fi
  if [[ $merge == 1 && $rc -eq 0 ]]; then
    mkdir -p "$ROOT/tests/fuzz/corpus/$t"
    "$bin" -merge=1 -timeout=10 -rss_limit_mb=2048 "$ROOT/tests/fuzz/corpus/$t" "$work" >"$log.merge" 2>&1 ||
      echo "fuzz.sh: merge for $t failed, see $log.merge" >&2
  fi
done

echo
echo "==== fuzz.sh: summary (${seconds} s per target, logs in $build_dir/fuzz-logs) ===="
printf '%s\n' "${rows[@]}"
if [[ ${#failures[@]} -gt 0 ]]; then
  echo "failed: ${failures[*]} — reproduce with: $build_dir/bin/fuzz/fuzz_<target> <input>"
fi
echo "fuzz: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
