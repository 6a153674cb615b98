#!/usr/bin/env bash
# arm-demo.sh — a six-joint arm on three virtual CAN buses, one hdtorqued instance per bus, and one
# client process commanding all six joints through the torque exchange. Also: tools/demo.sh --arm.
#
#   tools/arm-demo.sh [--cycles N] [--build-dir DIR] [--out DIR] [--afc-off] [--compare DIR]
#
# The client requests every joint's AFC (config/arm/armK.yaml: afc.mode dob); --afc-off runs the
# same demo with the AFC off (default output out/arm-afc-off), the comparison run: a later run with
# the AFC prints, per joint, y - r rms with the AFC next to that run's (--compare DIR, default
# out/arm-afc-off when it holds a run).
#
# 1. builds hdtorqued, hd-vdrive, hdtorquectl and hdtorque-arm-client (tools/demo.sh's way);
# 2. brings up vcan0..vcan2 (natively, or inside user-mode Linux: tools/uml-exec.sh) and runs there,
#    per bus k: two hd-vdrive processes in lockstep (node ids 2k+1, 2k+2,
#    config/hdtorqued-demo-vdrive.yaml) and `hdtorqued --instance armk` with config/arm/armk.yaml
#    (both joints `reference: {type: external}`); then clients/cpp/examples/arm_client.cpp
#    (hdtorque-arm-client) opens the six exchange segments /dev/shm/hdtorque.armk.jointN and writes an
#    impedance + gravity-like reference to each joint in every cycle of its own bus, until the first
#    joint has had --cycles cycles (default 3000),
#    recording one CSV per joint; then SIGTERM to every instance;
# 3. prints per bus: cycles completed vs SYNCs sent (candump of the bus), missed TPDOs
#    (hdtorquectl --instance armk status --json; also taken every few seconds while the client runs:
#    status-run-armk.json, the AFC state the summary shows), client-to-drive latency (cycles from a reference
#    written to the state block reporting it taken in: median / max), CPU time per instance
#    (/proc/PID/stat utime + stime over the run), and writes one plot per joint (reference written,
#    reference in use, measured torque; y - r, its harmonic 2 and 4 ripple per half motor revolution
#    and the motor speed) with tools/plot_arm.py into the output directory (default out/arm), and
#    per joint: whether its AFC was on, y - r rms over the run, in the windows where harmonic 2 or 4
#    of the motor angle crosses the plant's first resonance, and the median h2 / h4 ripple.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
OUT=$ROOT/out/arm
BUILD=$ROOT/build
CYCLES=3000
inner=0
AFC_OFF=0
COMPARE=""
out_set=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --cycles) CYCLES=$2; shift 2 ;;
    --build-dir) BUILD=$(readlink -f "$2"); shift 2 ;;
    --out) OUT=$(readlink -f "$2"); out_set=1; shift 2 ;;
    --afc-off) AFC_OFF=1; shift ;;
    --compare) COMPARE=$(readlink -f "$2"); shift 2 ;;
    --inner) inner=1; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "arm-demo.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done
[[ $CYCLES =~ ^[0-9]+$ && $CYCLES -gt 0 ]] || { echo "arm-demo.sh: --cycles needs a positive number" >&2; exit 2; }
[[ $AFC_OFF == 1 && $out_set == 0 ]] && OUT=$ROOT/out/arm-afc-off
BIN=$BUILD/bin
BUSES=(0 1 2)
client_afc=()
[[ $AFC_OFF == 1 ]] && client_afc=(--afc-off)

if [[ $inner == 1 ]]; then
  # ---- runs where vcan0..vcan2 exist (natively or as the user-mode Linux guest's job) ------------
  pids=()
  cleanup_inner() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
  trap cleanup_inner EXIT
  ctl() { local k=$1; shift; "$BIN/hdtorquectl" --instance "arm$k" --timeout 10000 "$@"; }
  cpu_ticks() { awk '{ print $14 + $15 }' "/proc/$1/stat" 2>/dev/null || echo 0; }

  mkdir -p "$OUT/configs"
  for k in "${BUSES[@]}"; do
    if ! "$BIN/hdtorqued" --check-config "config/arm/arm$k.yaml" > "$OUT/check-config.log" 2>&1; then
      echo "arm-demo: config/arm/arm$k.yaml refused: $(head -n 1 "$OUT/check-config.log")" >&2
      exit 2
    fi
    cp "config/arm/arm$k.yaml" "$OUT/configs/arm$k.yaml"
  done

  declare -A daemon
  for k in "${BUSES[@]}"; do
    stdbuf -oL candump -L "vcan$k,080:7FF" > "$OUT/sync-vcan$k.log" 2>/dev/null & pids+=($!)
    for n in $((2 * k + 1)) $((2 * k + 2)); do
      "$BIN/hd-vdrive" --config config/hdtorqued-demo-vdrive.yaml --scenario config/scenarios/quasi_constant.yaml \
          --iface "vcan$k" --node-id "$n" --time-mode lockstep > "$OUT/hd-vdrive-$n.log" 2>&1 & pids+=($!)
    done
  done
  echo "arm-demo: 6 hd-vdrive started on vcan0..vcan2 (lockstep); starting hdtorqued --instance arm0..arm2"
  sleep 0.5
  # One instance after the other: each boots (SDO configuration) while the ones before it cycle,
  # not all three at once on a loaded machine.
  running() { ctl "$1" status --json 2>/dev/null | grep -q '"daemon_state":"running"'; }
  for k in "${BUSES[@]}"; do
    "$BIN/hdtorqued" --instance "arm$k" --config "$OUT/configs/arm$k.yaml" > "$OUT/hdtorqued-arm$k.log" 2>&1 &
    daemon[$k]=$!
    pids+=($!)
    t_end=$((SECONDS + 300))
    until running "$k"; do
      kill -0 "${daemon[$k]}" 2>/dev/null || { echo "arm-demo: arm$k exited; see $OUT/hdtorqued-arm$k.log" >&2; exit 1; }
      (( SECONDS < t_end )) || { echo "arm-demo: arm$k not running after 300 s; see $OUT/hdtorqued-arm$k.log" >&2; exit 1; }
      sleep 0.5
    done
    echo "arm-demo: arm$k (vcan$k, joints $((2 * k + 1)) and $((2 * k + 2))) under control"
  done
  for k in "${BUSES[@]}"; do
    running "$k" || { echo "arm-demo: arm$k no longer running; see $OUT/hdtorqued-arm$k.log" >&2; exit 1; }
  done
  echo "arm-demo: all joints under control"
  for k in "${BUSES[@]}"; do
    echo "${daemon[$k]} $(cpu_ticks "${daemon[$k]}")" > "$OUT/cpu0-arm$k"
    ctl "$k" status --json > "$OUT/status0-arm$k.json" || true
    grep -c ' 080#' "$OUT/sync-vcan$k.log" > "$OUT/syncs0-vcan$k" || true
  done
  date +%s.%N > "$OUT/t0"
  rc=0
  joints=()
  for k in "${BUSES[@]}"; do joints+=(--joint "arm$k:joint$((2 * k + 1))" --joint "arm$k:joint$((2 * k + 2))"); done
  "$BIN/hdtorque-arm-client" "${joints[@]}" --out "$OUT" --cycles "$CYCLES" "${client_afc[@]}" \
      > "$OUT/arm-client.log" 2>&1 &
  client=$!
  # Every instance's status while the client streams (its AFC request in force): the last one
  # taken with the client still running is status-run-armK.json.
  while kill -0 "$client" 2>/dev/null; do
    sleep 3
    for k in "${BUSES[@]}"; do
      if ctl "$k" status --json > "$OUT/status-run-arm$k.tmp" 2>/dev/null && kill -0 "$client" 2>/dev/null; then
        mv "$OUT/status-run-arm$k.tmp" "$OUT/status-run-arm$k.json"
      fi
    done
  done
  rm -f "$OUT"/status-run-arm*.tmp
  wait "$client" || rc=$?
  [[ $rc == 0 ]] || echo "arm-demo: the client exited $rc; see $OUT/arm-client.log" >&2
  date +%s.%N > "$OUT/t1"
  for k in "${BUSES[@]}"; do
    echo "${daemon[$k]} $(cpu_ticks "${daemon[$k]}")" > "$OUT/cpu1-arm$k"
    ctl "$k" status --json > "$OUT/status-arm$k.json" || true
    grep -c ' 080#' "$OUT/sync-vcan$k.log" > "$OUT/syncs-vcan$k" || true   # SYNCs on the bus by now
  done
  for k in "${BUSES[@]}"; do kill -TERM "${daemon[$k]}" 2>/dev/null || true; done
  for k in "${BUSES[@]}"; do
    r=0
    wait "${daemon[$k]}" || r=$?
    echo "arm-demo: arm$k exit status $r"
    [[ $r == 0 ]] || rc=1
  done
  sleep 0.3
  getconf CLK_TCK > "$OUT/clk_tck"
  exit "$rc"
fi

# ---- 1. dependencies and build ----------------------------------------------------------------
tools/install-deps.sh || { echo "arm-demo.sh: missing Debian packages (see above)" >&2; exit 1; }
echo "arm-demo: building into $BUILD"
mkdir -p "$BUILD"
if [[ ! -f $BUILD/CMakeCache.txt ]]; then
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DHDT_WERROR=ON > "$BUILD/arm-demo-configure.log" 2>&1 \
    || { cat "$BUILD/arm-demo-configure.log" >&2; exit 1; }
fi
cmake --build "$BUILD" --target hdtorqued hd-vdrive hdtorquectl hdtorque-arm-client -j "${HDT_JOBS:-2}" | tail -n 1

# ---- 2. the run on vcan0..vcan2 ----------------------------------------------------------------
rm -rf "$OUT"
mkdir -p "$OUT"
t0=$SECONDS
rc=0
inner_afc=()
[[ $AFC_OFF == 1 ]] && inner_afc=(--afc-off)
tools/uml-exec.sh --timeout 900 "$ROOT/tools/arm-demo.sh" --inner --build-dir "$BUILD" --out "$OUT" --cycles "$CYCLES" \
  "${inner_afc[@]}" || rc=$?
echo "arm-demo: bus run took $((SECONDS - t0)) s"

# ---- 3. summary, plots ---------------------------------------------------------------------
compare=()
if [[ $AFC_OFF == 0 ]]; then
  [[ -z $COMPARE && -f $ROOT/out/arm-afc-off/summary.json ]] && COMPARE=$ROOT/out/arm-afc-off
  [[ -n $COMPARE ]] && compare=(--compare "$COMPARE")
fi
/usr/bin/python3 tools/plot_arm.py --dir "$OUT" --buses 3 "${compare[@]}" || rc=1
exit "$rc"
