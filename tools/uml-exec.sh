#!/usr/bin/env bash
# uml-exec.sh — run one script with vcan interfaces (vcan0..vcan3 up), natively when the kernel
# has SocketCAN, otherwise inside Debian's user-mode Linux kernel booted on the host's root file
# system (the same approach as tools/vcan-run.sh, which runs ctest; this runs anything).
#
#   tools/uml-exec.sh [--timeout S] [--mem 1024M] [--private-tmp | --host-tmp] SCRIPT [ARGS...]
#
# The script runs as root in the guest with the working directory it was started from, stdout and
# stderr go to this script's stdout, and its exit status is this script's exit status.
# Files: the guest's root is the host's root file system, WRITABLE and as root: whatever the script
# writes outside /tmp, /run and /dev/shm is written on the host (e.g. a daemon's /var/lib/...).
# /run and /dev/shm are the guest's own (empty tmpfs, gone at the end). /tmp: --private-tmp (the
# default) gives the guest its own empty /tmp, so files written below /tmp are LOST when the guest
# ends (the working directory and the script's directory stay the host's even below /tmp); write
# results below the working directory. --host-tmp: the guest uses the host's /tmp.
# Exit status: the script's; 124 timeout; 125 the guest failed before the script gave a result.
# Environment: HDT_VCAN_MODE auto (default) | native | uml. Inside the guest HDT_UNDER_UML=1.
# Natively (a kernel with vcan) the script simply runs here: the file notes above do not apply.
set -euo pipefail

TIMEOUT_S=600
MEM=1024M
HOST_TMP=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --timeout) TIMEOUT_S=$2; shift 2 ;;
    --mem) MEM=$2; shift 2 ;;
    --private-tmp) HOST_TMP=0; shift ;;
    --host-tmp) HOST_TMP=1; shift ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; break ;;
    *) break ;;
  esac
done
[[ $# -ge 1 ]] || { echo "usage: tools/uml-exec.sh [--timeout S] [--mem SIZE] [--private-tmp|--host-tmp] SCRIPT [ARGS...]" >&2; exit 2; }
SCRIPT=$(readlink -f "$1"); shift
[[ -x $SCRIPT ]] || { echo "uml-exec: $SCRIPT is not an executable file" >&2; exit 2; }
WORKDIR=$(pwd -P)
MODE=${HDT_VCAN_MODE:-auto}
IFACES=(vcan0 vcan1 vcan2 vcan3)

native_ok() {
  [[ -d /sys/class/net/vcan0 ]] && return 0
  command -v ip >/dev/null 2>&1 || return 1
  modprobe -q vcan 2>/dev/null || true
  ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0 2>/dev/null
}

if [[ $MODE == native ]] || { [[ $MODE == auto ]] && native_ok; }; then
  for n in "${IFACES[@]}"; do
    [[ -d /sys/class/net/$n ]] || ip link add dev "$n" type vcan 2>/dev/null || true
    ip link set up "$n" 2>/dev/null || true
  done
  exec timeout --kill-after=10 "$TIMEOUT_S" "$SCRIPT" "$@"
fi

UML_BIN=${HDT_UML_BIN:-/usr/bin/linux}
[[ -x $UML_BIN ]] || { echo "uml-exec: no user-mode Linux at $UML_BIN (apt-get install user-mode-linux kmod iproute2)" >&2; exit 125; }
RUN=$(mktemp -d "${WORKDIR}/.uml-exec.XXXXXX")
trap 'rm -rf "$RUN"' EXIT
{
  echo '#!/bin/bash'
  echo 'export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin'
  echo 'export HOME=/root LANG=C.UTF-8 LC_ALL=C.UTF-8 HDT_UNDER_UML=1'
  while IFS= read -r v; do
    case "$v" in HDT_*|GTEST_*) printf 'export %s=%q\n' "$v" "${!v}" ;; esac
  done < <(compgen -e)
  printf 'RUN=%q\nWORKDIR=%q\nSCRIPT=%q\nHOST_TMP=%q\n' "$RUN" "$WORKDIR" "$SCRIPT" "$HOST_TMP"
  printf 'ARGS=('; [[ $# -gt 0 ]] && printf '%q ' "$@"; echo ')'
  printf 'IFACES=('; printf '%q ' "${IFACES[@]}"; echo ')'
  cat <<'GUEST'
finish() { echo "$1" > "$RUN/status.tmp" && mv -f "$RUN/status.tmp" "$RUN/status"; sync; halt -f -p 2>/dev/null || poweroff -f; sleep 60; }
fail() { echo "uml-exec (guest): $*" >> "$RUN/out.log"; finish 125; }
mount -t proc proc /proc || fail "mount /proc"
mount -t sysfs sysfs /sys || fail "mount /sys"
mountpoint -q /dev || mount -t devtmpfs devtmpfs /dev || true
mkdir -p /dev/pts /dev/shm && mount -t devpts devpts /dev/pts || true
[[ -e /dev/fd ]] || ln -s /proc/self/fd /dev/fd
PRIVATE=(/run /dev/shm)
[[ $HOST_TMP == 1 ]] || PRIVATE=(/tmp "${PRIVATE[@]}")
for t in "${PRIVATE[@]}"; do mount -t tmpfs -o mode=1777 tmpfs "$t" || fail "tmpfs $t"; done
for p in "$RUN" "$WORKDIR" "$(dirname "$SCRIPT")"; do
  case "$p" in
    /tmp|/tmp/*) [[ $HOST_TMP == 1 ]] || { mkdir -p "$p"; mount -t hostfs -o "$p" hostfs "$p"; } || fail "hostfs $p" ;;
    /run/*|/dev/shm/*) { mkdir -p "$p"; mount -t hostfs -o "$p" hostfs "$p"; } || fail "hostfs $p" ;;
  esac
done
ip link set dev lo up
MODDIR=/usr/lib/uml/modules/$(uname -r)/kernel
for m in net/can/can.ko net/can/can-raw.ko net/can/can-bcm.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  insmod "$MODDIR/$m" 2>>"$RUN/out.log" || fail "insmod $m"
done
for n in "${IFACES[@]}"; do ip link add dev "$n" type vcan && ip link set up "$n" || fail "vcan $n"; done
cd "$WORKDIR" || fail "cd $WORKDIR"
"$SCRIPT" "${ARGS[@]}" >> "$RUN/out.log" 2>&1 < /dev/null
finish $?
GUEST
} > "$RUN/init.sh"
chmod 755 "$RUN/init.sh"
: > "$RUN/out.log"
# Stream the guest's output while it runs.
tail -n +1 -F "$RUN/out.log" 2>/dev/null &
TAIL=$!
set +e
env -i HOME="$RUN" TMPDIR="$RUN" PATH=/usr/bin:/bin timeout --kill-after=10 "$TIMEOUT_S" "$UML_BIN" \
  "mem=$MEM" root=/dev/root rootfstype=hostfs rootflags=/ rw quiet "init=$RUN/init.sh" \
  con=null con0=fd:0,fd:1 "umid=hdtx$$" < /dev/null > "$RUN/console.log" 2>&1
uml_rc=$?
set -e
sleep 0.3
kill "$TAIL" 2>/dev/null || true
wait "$TAIL" 2>/dev/null || true
if [[ $uml_rc -eq 124 || $uml_rc -eq 137 ]]; then echo "uml-exec: TIMEOUT after ${TIMEOUT_S} s" >&2; exit 124; fi
if [[ ! -f $RUN/status ]]; then
  echo "uml-exec: the guest ended without a result (status $uml_rc); console:" >&2
  tail -n 20 "$RUN/console.log" >&2
  exit 125
fi
exit "$(cat "$RUN/status")"
