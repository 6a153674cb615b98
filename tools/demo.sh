#!/usr/bin/env bash
# demo.sh — the paper's quasi-constant-speed experiment on a virtual CAN bus, with one command.
#
#   tools/demo.sh [--imc-revs N] [--afc-revs N] [--kind dob|conventional] [--preview off|auto|N]
#                 [--build-dir DIR] [--out DIR] [--iface IFACE] [--no-build]
#   tools/demo.sh --arm [ARM-DEMO OPTIONS]   six joints on three buses, one client: tools/arm-demo.sh
#
# 1. installs missing Debian packages (tools/install-deps.sh; as root), builds hdtorqued,
#    hd-vdrive, hdtorquectl and hdtorque-sim into build/ (or --build-dir);
# 2. brings up vcan0 — natively when the kernel has SocketCAN, otherwise inside user-mode Linux
#    (tools/uml-exec.sh) — and runs there: hd-vdrive (lockstep: plant time advances one period per
#    SYNC, so slow wall-clock time does not matter; config/hdtorqued-demo-vdrive.yaml) with
#    config/scenarios/quasi_constant.yaml, and
#    hdtorqued with config/hdtorqued-demo.yaml. IMC alone for the first --imc-revs motor revolutions
#    (default 8), then the controller switches the DOB-based AFC on by itself at that revolution
#    (controller.afc.switch_on_revolution, written into a copy of the configuration: the switch-on
#    lands at the same motor angle on every run, whatever the wall clock does), and the run
#    continues for --afc-revs revolutions (default 32, enough for both harmonics to settle); then
#    SIGTERM (ramp to zero, disable, exit 0);
# 3. writes out/demo/: telemetry.csv, summary.json (afc_on_s, per-harmonic ripple before/after
#    per half revolution and with the noise averaged, the noise floor of a window,
#    reduction, convergence in revolutions, the rise above IMC alone after the switch-on, cycle
#    timing), candump.log, the two programs' logs, the configuration used, and
#    PNG plots (torque vs motor angle, ripple per harmonic over revolutions, error spectrum in
#    harmonic orders, cycle timing); prints a summary table.
# Takes about a minute natively and a few minutes under user-mode Linux.
# --preview: the gravity reference's reference.preview in the copy of the configuration (default
#    auto: the IMC follows r(k + 21), so the torque is not 20 ms late on the gravity profile; off:
#    as config/hdtorqued-demo.yaml, about 1.1 Nm late at 51 Nm/s; summary.json "tracking");
# --out DIR instead of out/demo (not below /tmp: under user-mode Linux the guest's /tmp is its own);
# --iface IFACE instead of vcan0 (it must exist, or be creatable);
# --no-build: use the programs already in the build directory (no package check, no build).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
OUT=$ROOT/out/demo
BUILD=$ROOT/build
IMC_REVS=8
AFC_REVS=32
KIND=dob
PREVIEW=auto
IFACE=vcan0
NO_BUILD=0

inner=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --imc-revs) IMC_REVS=$2; shift 2 ;;
    --afc-revs) AFC_REVS=$2; shift 2 ;;
    --kind) KIND=$2; shift 2 ;;
    --preview) PREVIEW=$2; shift 2 ;;
    --build-dir) BUILD=$(readlink -f "$2"); shift 2 ;;
    --out) mkdir -p "$2"; OUT=$(readlink -f "$2"); shift 2 ;;
    --iface) IFACE=$2; shift 2 ;;
    --no-build) NO_BUILD=1; shift ;;
    --inner) inner=1; shift ;;
    --arm) shift; exec "$ROOT/tools/arm-demo.sh" "$@" ;;
    -h|--help) sed -n '2,/^set -euo/{/^set -euo/d;p;}' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "demo.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done
BIN=$BUILD/bin
SOCK=/tmp/hdtorqued-demo.sock   # control_socket.path of config/hdtorqued-demo.yaml

if [[ $inner == 1 ]]; then
  # ---- runs where vcan0 exists (natively or as the user-mode Linux guest's job) ----------------
  cd "$ROOT"
  if [[ ! -d /sys/class/net/$IFACE ]]; then
    ip link add dev "$IFACE" type vcan 2>/dev/null && ip link set up "$IFACE" ||
      { echo "demo: no interface $IFACE (and it cannot be created)" >&2; exit 1; }
  fi
  pids=()
  cleanup_inner() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
  trap cleanup_inner EXIT
  ctl() { "$BIN/hdtorquectl" --socket "$SOCK" --timeout 10000 "$@"; }
  # The newest telemetry row (plant time, motor angle, under control?): cheaper than asking the
  # daemon, and exact in lockstep.
  newest() { tail -n 1 "$OUT/telemetry.csv" 2>/dev/null || true; }
  # Column numbers (1-based) of the telemetry CSV, looked up by name in its header line.
  col() { head -n 1 "$OUT/telemetry.csv" 2>/dev/null | tr ',' '\n' | grep -n -x "$1" | cut -d: -f1; }
  c_theta="" c_ctrl="" c_afc=""
  candump -L "$IFACE" > "$OUT/candump.log" 2>/dev/null & pids+=($!)
  "$BIN/hd-vdrive" --config config/hdtorqued-demo-vdrive.yaml --scenario config/scenarios/quasi_constant.yaml \
      --iface "$IFACE" --time-mode lockstep > "$OUT/hd-vdrive.log" 2>&1 & pids+=($!)
  sleep 0.5
  # The AFC switched on by the controller at a fixed revolution (lockstep: a fixed motor angle).
  # The gravity reference previewed by --preview (reference.preview).
  awk -v n="$IMC_REVS" -v k="$KIND" -v p="$PREVIEW" '
    /^ *mode: off .*switched on at run time/ && !done {
      ind = $0; sub(/[^ ].*$/, "", ind)
      print ind "mode: off"
      print ind "switch_on_revolution: " n "     # the controller switches its AFC on here"
      print ind "switch_on_mode: " k
      done = 1; next
    }
    /^ *gear_ratio: / && !pdone {
      print
      ind = $0; sub(/[^ ].*$/, "", ind)
      print ind "preview: " p "     # tools/demo.sh --preview"
      pdone = 1; next
    }
    { print }' config/hdtorqued-demo.yaml > "$OUT/hdtorqued-demo.yaml"
  grep -q switch_on_revolution "$OUT/hdtorqued-demo.yaml" ||
    { echo "demo: config/hdtorqued-demo.yaml has no 'mode: off' line to extend" >&2; exit 1; }
  grep -q "preview: " "$OUT/hdtorqued-demo.yaml" ||
    { echo "demo: config/hdtorqued-demo.yaml has no 'gear_ratio:' line to extend" >&2; exit 1; }
  "$BIN/hdtorqued" --config "$OUT/hdtorqued-demo.yaml" --iface "$IFACE" \
      --telemetry "$OUT/telemetry.csv" > "$OUT/hdtorqued.log" 2>&1 &
  daemon=$!
  echo "demo: hd-vdrive and hdtorqued started on $IFACE (lockstep)"
  theta0=""
  t_end=$((SECONDS + 600))
  last_ok=$SECONDS
  phase=imc
  while (( SECONDS < t_end )); do
    if (( SECONDS - last_ok > 120 )); then echo "demo: hdtorqued not running for 120 s, giving up" >&2; break; fi
    if ! kill -0 "$daemon" 2>/dev/null; then echo "demo: hdtorqued exited early" >&2; break; fi
    if [[ -z $c_theta || -z $c_ctrl ]]; then
      # The header may not be written yet (or only partly): look again until both columns are there.
      c_theta=$(col theta_m_rad || true) c_ctrl=$(col controlling || true) c_afc=$(col afc_mode || true)
      [[ -n $c_theta && -n $c_ctrl && -n $c_afc ]] || { c_theta="" c_ctrl="" c_afc=""; sleep 0.05; continue; }
    fi
    IFS=, read -r -a row <<<"$(newest)"
    theta=${row[c_theta - 1]:-0} ctrl=${row[c_ctrl - 1]:-0} afc=${row[c_afc - 1]:-0}
    if [[ $ctrl == 1 ]]; then
      last_ok=$SECONDS
      if [[ -z $theta0 ]]; then
        theta0=$(awk -F, -v c="$c_ctrl" -v t="$c_theta" 'NR > 1 && $c == 1 { print $t; exit }' "$OUT/telemetry.csv")
        echo "demo: drive operation enabled, IMC alone"
      fi
      revs=$(awk -v a="$theta" -v b="$theta0" 'BEGIN { printf "%.2f", (a - b) / 6.283185307 }')
      if [[ $phase == imc && $afc != 0 ]]; then
        echo "demo: AFC ($KIND) switched on by the controller at revolution $IMC_REVS (seen in telemetry at $revs)"
        phase=afc
      elif [[ $phase == imc ]] && awk -v r="$revs" -v n="$((IMC_REVS + 2))" 'BEGIN { exit !(r >= n) }'; then
        echo "demo: $revs revolutions and the AFC is still off (see $OUT/hdtorqued.log)" >&2
        break
      elif [[ $phase == afc ]] && awk -v r="$revs" -v n="$((IMC_REVS + AFC_REVS))" 'BEGIN { exit !(r >= n) }'; then
        echo "demo: $revs revolutions: stopping"
        break
      fi
    fi
    sleep 0.05
  done
  ctl stats > "$OUT/stats.txt" 2>&1 || true
  kill -TERM "$daemon" 2>/dev/null || true
  rc=0
  wait "$daemon" || rc=$?
  echo "demo: hdtorqued exit status $rc (SIGTERM: ramp to zero, disable, pre-operational)"
  sleep 0.3
  exit "$rc"
fi

# ---- 1. dependencies and build ----------------------------------------------------------------
# As root it installs what is missing; as an ordinary user it prints the apt-get line and stops.
if [[ $NO_BUILD == 1 ]]; then
  for p in hdtorqued hd-vdrive hdtorquectl; do
    [[ -x $BUILD/bin/$p ]] || { echo "demo.sh: --no-build: $BUILD/bin/$p is missing" >&2; exit 1; }
  done
else
tools/install-deps.sh || { echo "demo.sh: missing Debian packages (see above)" >&2; exit 1; }
echo "demo: building into $BUILD"
mkdir -p "$BUILD"
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DHDT_WERROR=ON > "$BUILD/demo-configure.log" 2>&1 \
  || { cat "$BUILD/demo-configure.log" >&2; exit 1; }
cmake --build "$BUILD" --target hdtorqued hd-vdrive hdtorquectl hdtorque-sim -j "${HDT_JOBS:-2}" | tail -n 1
fi

# ---- 2. the run on vcan0 ---------------------------------------------------------------------
if [[ $OUT == "$ROOT/out/demo" ]]; then rm -rf "$OUT"; fi
mkdir -p "$OUT"
rm -f "$OUT"/telemetry.csv* "$OUT"/summary.json "$OUT"/candump.log "$OUT"/*.png
t0=$SECONDS
tools/uml-exec.sh --timeout 900 "$ROOT/tools/demo.sh" --inner --build-dir "$BUILD" --out "$OUT" --iface "$IFACE" \
  --imc-revs "$IMC_REVS" --afc-revs "$AFC_REVS" --kind "$KIND" --preview "$PREVIEW"
echo "demo: bus run took $((SECONDS - t0)) s"
[[ -s $OUT/telemetry.csv ]] || { echo "demo: no telemetry was written; see $OUT/hdtorqued.log" >&2; exit 1; }

# ---- 3. summary, plots ---------------------------------------------------------------------
/usr/bin/python3 tools/plot_demo.py --telemetry "$OUT/telemetry.csv" --out "$OUT" --harmonics 2,4
