#!/usr/bin/env bash
# newcomer-walk.sh — a newcomer's first hour as a script: the documented steps, run as written on a
# virtual CAN bus (natively when the kernel has SocketCAN, else inside user-mode Linux through
# tools/uml-exec.sh), each one checked (exit status, files written, what status says).
#
#   tools/newcomer-walk.sh [--build-dir DIR] [--out DIR] [--step NAME]... [--timeout S]
#
# Steps (all by default, in this order; --step runs only the ones named):
#   help           every program answers --help (with EXAMPLES) and --version
#   wrong-node     hdtorqued configured for a node nobody answers: `hdtorquectl status` shows the
#                  axis waiting for its boot-up and the last error (no drive needed)
#   demo           README quick start, short: tools/demo.sh --no-build --imc-revs 1 --afc-revs 1
#                  (hd-vdrive + hdtorqued, AFC switched on at run time, SIGTERM exit 0, plots)
#   clients        README "Commanding torque from your program": the axis on reference.type external,
#                  the C++ example (hdtorque-impedance-example) and a Python client for a few seconds
#                  each against hd-vdrive; their commands must be accepted
#   commissioning  docs/commissioning.md "Trying it without hardware": hd-vdrive with a plant the
#                  service was not told about (ident_resonance_07), wait until the axis controls,
#                  hdtorquectl identify --axis joint1 (a short excitation), design --model
#
# Needs the programs built in DIR (default build/: hdtorqued hd-vdrive hdtorquectl
# hdtorque-impedance-example). Writes out/newcomer/ (or --out; not below /tmp, which is private to
# the user-mode Linux guest): one directory per step with its logs and files. Takes a few minutes
# under user-mode Linux. Prints "newcomer-walk: N passed, M failed" last; exit 0 when all passed.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
BUILD=$ROOT/build
OUT=$ROOT/out/newcomer
TIMEOUT_S=900
STEPS=()
inner=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build-dir) BUILD=$(readlink -f "$2"); shift 2 ;;
    --out) mkdir -p "$2"; OUT=$(readlink -f "$2"); shift 2 ;;
    --step) STEPS+=("$2"); shift 2 ;;
    --timeout) TIMEOUT_S=$2; shift 2 ;;
    --inner) inner=1; shift ;;
    -h|--help) sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "newcomer-walk: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done
ALL_STEPS=(help wrong-node demo clients commissioning)
[[ ${#STEPS[@]} -gt 0 ]] || STEPS=("${ALL_STEPS[@]}")
for s in "${STEPS[@]}"; do
  [[ " ${ALL_STEPS[*]} " == *" $s "* ]] || { echo "newcomer-walk: unknown step '$s' (${ALL_STEPS[*]})" >&2; exit 2; }
done
BIN=$BUILD/bin

if [[ $inner == 0 ]]; then
  for p in hdtorqued hd-vdrive hdtorquectl hdtorque-impedance-example; do
    [[ -x $BIN/$p ]] || { echo "newcomer-walk: $BIN/$p missing: build first (cmake --build $BUILD)" >&2; exit 2; }
  done
  rm -rf "$OUT"
  mkdir -p "$OUT"
  args=(--inner --build-dir "$BUILD" --out "$OUT")
  for s in "${STEPS[@]}"; do args+=(--step "$s"); done
  t0=$SECONDS
  set +e
  # A private /tmp for the guest: every result goes below OUT (on the host).
  "$ROOT/tools/uml-exec.sh" --timeout "$TIMEOUT_S" --private-tmp "$ROOT/tools/newcomer-walk.sh" "${args[@]}"
  rc=$?
  set -e
  echo "newcomer-walk: $((SECONDS - t0)) s, results in $OUT"
  exit "$rc"
fi

# ---- inside: vcan exists (natively, or in the user-mode Linux guest) -------------------------------
# A bus of its own, so that the walk can run beside other vcan users on a native kernel.
IFACE=vcan_walk
if [[ ! -d /sys/class/net/$IFACE ]]; then
  ip link add dev "$IFACE" type vcan 2>/dev/null && ip link set up "$IFACE" 2>/dev/null || IFACE=vcan0
fi
passed=0 failed=0
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
ok() { echo "  ok    $*"; passed=$((passed + 1)); }
bad() { echo "  FAIL  $*"; failed=$((failed + 1)); }
check() {  # check DESCRIPTION COMMAND...: passes when COMMAND exits 0
  local what=$1; shift
  if "$@"; then ok "$what"; else bad "$what"; fi
}
# A daemon configuration for this walk: config/hdtorqued-demo.yaml on IFACE, its own socket and
# instance, with the edits given as sed expressions.
make_config() {  # make_config OUTFILE SOCKET [sed expressions...]
  local f=$1 sock=$2; shift 2
  local sed_args=(-e "s|^  path: .*|  path: $sock|" -e "s|^  interface: .*|  interface: $IFACE|" -e 's|^  file: .*|  file: ""|')
  for e in "$@"; do sed_args+=(-e "$e"); done
  { echo "instance: walk"; sed "${sed_args[@]}" config/hdtorqued-demo.yaml; } > "$f"
}
# Waits up to S seconds for COMMAND to succeed.
wait_for() {  # wait_for S COMMAND...
  local s=$1; shift
  local end=$((SECONDS + s))
  while (( SECONDS < end )); do "$@" >/dev/null 2>&1 && return 0; sleep 0.5; done
  return 1
}
# The axis controls: "controlling" in `status`.
controlling() { "$BIN/hdtorquectl" --config "$1" status 2>/dev/null | grep -q '^  controlling'; }
stop() {  # stop PID: SIGTERM, exit status
  kill -TERM "$1" 2>/dev/null || true
  local rc=0
  wait "$1" || rc=$?
  return "$rc"
}

step_help() {
  local d=$OUT/help
  mkdir -p "$d"
  for p in hdtorqued hdtorquectl hd-vdrive hdtorque-sim hdtorque-ident hdtorque-impedance-example; do
    [[ -x $BIN/$p ]] || continue
    check "$p --help has EXAMPLES" bash -c "'$BIN/$p' --help > '$d/$p.help' 2>&1 && grep -q '^EXAMPLES\$' '$d/$p.help'"
    check "$p --version" bash -c "'$BIN/$p' --version | grep -Eq '^$p [0-9]+\.[0-9]+\.[0-9]+ \(git '"
  done
  check "hdtorquectl identify --help exits 0" bash -c "'$BIN/hdtorquectl' identify --help >/dev/null"
}

step_wrong_node() {
  local d=$OUT/wrong-node cfg
  mkdir -p "$d"
  cfg=$d/hdtorqued.yaml
  make_config "$cfg" "$d/ctl.sock" 's|^    node_id: 1$|    node_id: 5|' 's|boot_timeout_ms: .*|boot_timeout_ms: 1000|'
  check "configuration with node 5 is valid" bash -c "'$BIN/hdtorqued' --check-config '$cfg' >/dev/null"
  "$BIN/hdtorqued" --config "$cfg" > "$d/hdtorqued.log" 2>&1 &
  local daemon=$!
  pids+=("$daemon")
  wait_for 30 "$BIN/hdtorquectl" --config "$cfg" status || true
  sleep 3
  "$BIN/hdtorquectl" --config "$cfg" status > "$d/status.txt" 2>&1 || true
  check "status: waiting for boot-up of node 5" grep -q 'waiting for boot-up of node 5 (no answer since' "$d/status.txt"
  check "status: last error names the missing boot-up" grep -q 'last error: boot: .*no boot-up' "$d/status.txt"
  check "status --json: controlling false, last_error set" bash -c "'$BIN/hdtorquectl' --config '$cfg' status --json |
    /usr/bin/python3 -c 'import json,sys; a=json.load(sys.stdin)[\"axes\"][0]; sys.exit(not (a[\"controlling\"] is False and a[\"last_error\"]))'"
  check "hdtorqued exits 0 on SIGTERM" stop "$daemon"
}

step_demo() {
  local d=$OUT/demo
  mkdir -p "$d"
  check "tools/demo.sh (short) exits 0" bash -c "'$ROOT/tools/demo.sh' --no-build --build-dir '$BUILD' --out '$d' --iface '$IFACE' \
    --imc-revs 1 --afc-revs 1 > '$d/demo.log' 2>&1"
  check "demo wrote telemetry.csv" test -s "$d/telemetry.csv"
  check "demo wrote summary.json" test -s "$d/summary.json"
  check "demo: AFC switched on at run time" grep -q 'AFC (dob) switched on' "$d/demo.log"
  check "demo: hdtorqued exit status 0" grep -q 'hdtorqued exit status 0' "$d/demo.log"
}

step_clients() {
  local d=$OUT/clients cfg
  mkdir -p "$d"
  cfg=$d/hdtorqued.yaml
  # README: the axis on reference.type external (group "": the control socket's own access check
  # alone; hold and fallback longer than the README's 3 and 20 cycles: a guest's processes wake up
  # late). The clients find this walk's control socket through HDTORQUE_SOCKET.
  make_config "$cfg" "$d/ctl.sock" \
    '/^    reference:$/,$d'
  cat >> "$cfg" <<'YAML'
    reference: {type: external, hold_cycles: 30, fallback_cycles: 100, ramp_ms: 100, safe: zero, group: ""}
YAML
  check "external-reference configuration is valid" bash -c "'$BIN/hdtorqued' --check-config '$cfg' >/dev/null"
  "$BIN/hd-vdrive" --config config/hdtorqued-demo-vdrive.yaml --iface "$IFACE" > "$d/hd-vdrive.log" 2>&1 &
  pids+=($!)
  local vdrive=$!
  "$BIN/hdtorqued" --config "$cfg" > "$d/hdtorqued.log" 2>&1 &
  local daemon=$!
  pids+=("$daemon")
  check "axis controls (status)" wait_for 120 controlling "$cfg"
  accepted() {
    "$BIN/hdtorquectl" --config "$cfg" status --json | /usr/bin/python3 -c \
      'import json,sys; print(json.load(sys.stdin)["axes"][0]["exchange"]["accepted"])' 2>/dev/null || echo 0
  }
  local before
  before=$(accepted)
  # Damping only (k = 0): the plant is free, a spring towards angle 0 would spin it up.
  check "C++ example runs 3 s and exits 0" bash -c "HDTORQUE_SOCKET='$d/ctl.sock' '$BIN/hdtorque-impedance-example' --axis joint1 --instance walk \
    --k 0 --d 0.02 --limit 5 --seconds 3 > '$d/impedance.log' 2>&1"
  check "C++ example prints its state lines" grep -q '^cycle .* source ' "$d/impedance.log"
  local after
  after=$(accepted)
  check "the daemon accepted the C++ example's commands ($before -> $after)" test "$after" -gt "$before"
  before=$after
  cat > "$d/client.py" <<'PY'
import sys, time
sys.path.insert(0, "clients/python")
from hdtorque_client import Client, ClientError
reads = torn = 0
with Client.open("joint1", "walk") as c:
    c.claim()
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        if not c.wait_next_cycle(0.1):
            continue
        try:
            s = c.read_state()
        except ClientError as e:  # a state block caught mid-write (a stalled guest): try the next cycle
            torn += 1
            continue
        reads += 1
        c.write_reference(max(-5.0, min(5.0, -0.02 * s["motor_speed_rad_s"])))
print("python client: %d states read, %d read_state() errors" % (reads, torn))
sys.exit(0 if reads > 0 else 1)
PY
  check "Python client runs 3 s and exits 0" bash -c "HDTORQUE_SOCKET='$d/ctl.sock' /usr/bin/python3 '$d/client.py' > '$d/python.log' 2>&1"
  after=$(accepted)
  check "the daemon accepted the Python client's commands ($before -> $after)" test "$after" -gt "$before"
  check "hdtorqued exits 0 on SIGTERM" stop "$daemon"
  kill "$vdrive" 2>/dev/null || true
  wait "$vdrive" 2>/dev/null || true
}

step_commissioning() {
  local d=$OUT/commissioning cfg
  mkdir -p "$d"
  cfg=$d/hdtorqued.yaml
  make_config "$cfg" "$d/ctl.sock"
  # docs/commissioning.md, "Trying it without hardware", with a short excitation.
  "$BIN/hd-vdrive" --config config/hdtorqued-demo-vdrive.yaml --scenario config/scenarios/ident_resonance_07.yaml \
    --iface "$IFACE" > "$d/hd-vdrive.log" 2>&1 &
  pids+=($!)
  local vdrive=$!
  "$BIN/hdtorqued" --config "$cfg" > "$d/hdtorqued.log" 2>&1 &
  local daemon=$!
  pids+=("$daemon")
  check "axis controls before identify (status)" wait_for 120 controlling "$cfg"
  check "identify --axis joint1 exits 0" bash -c "'$BIN/hdtorquectl' --config '$cfg' --timeout 20000 identify --axis joint1 \
    --periods 2 --samples 500 --out '$d/joint1.yaml' > '$d/identify.log' 2>&1"
  for f in joint1.yaml joint1.record.csv joint1-frf.csv; do check "identify wrote $f" test -s "$d/$f"; done
  if /usr/bin/python3 -c 'import numpy, matplotlib' 2>/dev/null; then
    check "identify wrote the Bode plot joint1.png" test -s "$d/joint1.png"
  fi
  check "design --model --axis joint1 exits 0" bash -c "'$BIN/hdtorquectl' design --model '$d/joint1.yaml' --axis joint1 \
    --config '$cfg' > '$d/design.txt' 2>&1"
  check "design proposes a controller section" grep -q '^controller:' "$d/design.txt"
  check "hdtorqued exits 0 on SIGTERM" stop "$daemon"
  kill "$vdrive" 2>/dev/null || true
  wait "$vdrive" 2>/dev/null || true
}

for s in "${STEPS[@]}"; do
  t0=$SECONDS
  echo "newcomer-walk: $s"
  "step_${s//-/_}"
  echo "newcomer-walk: $s took $((SECONDS - t0)) s"
done
echo "newcomer-walk: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
