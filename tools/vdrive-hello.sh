#!/usr/bin/env bash
# vdrive-hello.sh — a first look at the bus: start hd-vdrive on vcan0, read its device type (0x1000)
# and device name (0x1008, a segmented SDO upload) with cansend, and show its heartbeat, as candump
# prints them.
#
#   tools/vdrive-hello.sh [BUILD_DIR]                  on a kernel with vcan0 up
#   tools/uml-exec.sh tools/vdrive-hello.sh [BUILD_DIR] anywhere else (user-mode Linux)
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
BUILD=${1:-$ROOT/build}
IFACE=${HDT_VCAN_IFACE:-vcan0}
[[ -x $BUILD/bin/hd-vdrive ]] || { echo "vdrive-hello: no $BUILD/bin/hd-vdrive (build first: cmake --build $BUILD --target hd-vdrive)" >&2; exit 2; }
for t in candump cansend; do command -v $t >/dev/null || { echo "vdrive-hello: $t missing (apt-get install can-utils)" >&2; exit 2; }; done
ip link show "$IFACE" >/dev/null 2>&1 || { echo "vdrive-hello: no interface $IFACE (run it through tools/uml-exec.sh)" >&2; exit 2; }

log=$(mktemp)
candump -L "$IFACE" >"$log" &
dump=$!
sleep 0.3                                 # candump listening before the drive boots
"$BUILD/bin/hd-vdrive" --config "$ROOT/config/vdrive.yaml" --iface "$IFACE" >/dev/null 2>&1 &
drive=$!
trap 'kill $drive $dump 2>/dev/null; wait 2>/dev/null; rm -f "$log"' EXIT
sleep 1                                   # boot-up (701#00) and a few heartbeats
echo "cansend $IFACE 601#4000100000000000   # SDO upload 0x1000:00 (device type)"
cansend "$IFACE" 601#4000100000000000; sleep 0.3
echo "cansend $IFACE 601#4008100000000000   # SDO upload 0x1008:00 (device name, segmented)"
cansend "$IFACE" 601#4008100000000000; sleep 0.2
echo "cansend $IFACE 601#6000000000000000   # upload segment, toggle 0 -> 581#00 + 7 bytes \"hd-vdri\""
cansend "$IFACE" 601#6000000000000000; sleep 0.2
echo "cansend $IFACE 601#7000000000000000   # upload segment, toggle 1 -> 581#1B + 2 bytes \"ve\", last"
cansend "$IFACE" 601#7000000000000000; sleep 0.2
echo "cansend $IFACE 000#0101               # NMT start node 1 -> heartbeat 05 (operational)"
cansend "$IFACE" 000#0101; sleep 0.35
kill $dump; wait $dump 2>/dev/null || true
echo
echo "candump -L $IFACE (timestamp interface id#data):"
cat "$log"
grep -q ' 581#4300100092010200$' "$log" || { echo "vdrive-hello: no 0x1000 answer seen" >&2; exit 1; }
