#!/usr/bin/env bash
# vcan-run.sh — run the tests labelled `vcan` of a build directory on real SocketCAN interfaces.
#
#   tools/vcan-run.sh BUILD_DIR [-- extra ctest args]
#
# Where the host kernel can make vcan interfaces (a robot PC, most CI runners), it creates them and
# runs `ctest --test-dir BUILD_DIR -L vcan --output-on-failure` directly. Where it cannot (a kernel
# without CONFIG_CAN, no /lib/modules, no KVM), it boots Debian's user-mode Linux kernel (a Linux
# kernel that runs as an ordinary process) with the host's root file system as its root (hostfs),
# loads the CAN modules shipped with it, creates the same interfaces there and runs the same ctest
# command inside. The guest writes the ctest log and exit status into a host directory; this script
# prints the log and returns ctest's exit status.
#
# Interfaces, always: vcan0..vcan3 (up, default settings) and the ones listed in EXTRA_IFACES below.
# Tests find the default one in HDT_VCAN_IFACE (=vcan0).
#
# Environment:
#   HDT_VCAN_TIMEOUT  seconds before the whole run is killed (default 900)
#   HDT_VCAN_MODE     auto (default) | native | uml
#   HDT_UML_MEM       guest memory (default 1536M). Only pages the guest touches use host memory.
#   HDT_UML_KEEP      1: keep the guest's run directory (init script, console log) after the run
#
# Exit status: ctest's status; 2 usage; 124 timeout; 125 the runner or the guest failed before ctest
# gave a result; 77 (sanitizer) an AddressSanitizer build cannot run under user-mode Linux.
set -euo pipefail

die() { echo "vcan-run: $*" >&2; exit 125; }
usage() { echo "usage: tools/vcan-run.sh BUILD_DIR [-- extra ctest args]" >&2; exit 2; }

[[ $# -ge 1 ]] || usage
case "$1" in -h|--help) sed -n '2,26p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
BUILD_DIR_ARG=$1; shift
if [[ $# -gt 0 ]]; then
  [[ $1 == -- ]] || usage
  shift
fi
CTEST_EXTRA=("$@")

[[ -d $BUILD_DIR_ARG ]] || die "build directory '$BUILD_DIR_ARG' does not exist"
BUILD_DIR=$(cd "$BUILD_DIR_ARG" && pwd -P)
[[ -f $BUILD_DIR/CTestTestfile.cmake ]] || die "'$BUILD_DIR' is not a configured build directory (no CTestTestfile.cmake; configure with -DHDT_BUILD_TESTS=ON)"
SOURCE_DIR=$(sed -n 's/^CMAKE_HOME_DIRECTORY:INTERNAL=//p' "$BUILD_DIR/CMakeCache.txt" 2>/dev/null || true)
[[ -n $SOURCE_DIR ]] || SOURCE_DIR=$(cd "$(dirname "$0")/.." && pwd -P)
SANITIZERS=$(sed -n 's/^HDT_SANITIZERS:[A-Z]*=//p' "$BUILD_DIR/CMakeCache.txt" 2>/dev/null || true)

TIMEOUT_S=${HDT_VCAN_TIMEOUT:-900}
MODE=${HDT_VCAN_MODE:-auto}
UML_MEM=${HDT_UML_MEM:-1536M}
[[ $TIMEOUT_S =~ ^[0-9]+$ ]] || die "HDT_VCAN_TIMEOUT='$TIMEOUT_S' is not a number of seconds"
case "$MODE" in auto|native|uml) ;; *) die "HDT_VCAN_MODE='$MODE': expected auto, native or uml" ;; esac

# The interfaces every run provides. Each entry: NAME|ip-link-options|tc-qdisc (empty: none).
#   vcan_txq   a token-bucket qdisc that holds two frames (32 bytes) and passes about 8 frames/s:
#              lets tests see a full transmit queue (send returns ENOBUFS) on vcan, whose own
#              transmit path never blocks or fails.
#   vcan_flap  reserved for tests that take an interface down and up again.
#   vcan_ext   the external-reference test (tests/daemon/vcan_external_test.cpp).
BASE_IFACES=("vcan0||" "vcan1||" "vcan2||" "vcan3||")
EXTRA_IFACES=("vcan_txq||tbf rate 1kbit burst 32 limit 32" "vcan_flap||" "vcan_ext||")
ALL_IFACES=("${BASE_IFACES[@]}" "${EXTRA_IFACES[@]}")

CTEST_CMD=(ctest --test-dir "$BUILD_DIR" -L vcan --output-on-failure)

now_s() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

# ------------------------------------------------------------------------------------------------
# Native: the host kernel has SocketCAN.
# ------------------------------------------------------------------------------------------------
host_has_vcan() {
  [[ -d /sys/class/net/vcan0 ]] && return 0
  command -v ip >/dev/null 2>&1 || return 1
  modprobe -q vcan 2>/dev/null || true
  if ip link add dev vcan0 type vcan 2>/dev/null; then
    CREATED_NATIVE+=(vcan0)
    return 0
  fi
  return 1
}

setup_iface() {  # setup_iface NAME LINKOPTS QDISC  (used natively and, as text, in the guest)
  local name=$1 linkopts=$2 qdisc=$3
  if [[ ! -d /sys/class/net/$name ]]; then
    ip link add dev "$name" type vcan || return 1
    CREATED_NATIVE+=("$name")
  fi
  # shellcheck disable=SC2086
  [[ -z $linkopts ]] || ip link set dev "$name" $linkopts || return 1
  # shellcheck disable=SC2086
  [[ -z $qdisc ]] || tc qdisc replace dev "$name" root $qdisc || return 1
  ip link set dev "$name" up
}

run_native() {
  local t0 rc entry name linkopts qdisc missing=()
  t0=$(now_s)
  for entry in "${ALL_IFACES[@]}"; do
    IFS='|' read -r name linkopts qdisc <<<"$entry"
    if ! setup_iface "$name" "$linkopts" "$qdisc" 2>/dev/null; then
      missing+=("$name")
    fi
  done
  if [[ ${#missing[@]} -gt 0 ]]; then
    echo "vcan-run: warning: could not set up ${missing[*]} (needs root and vcan support in the kernel); tests that need them will fail or skip" >&2
  fi
  echo "vcan-run: native SocketCAN on $(uname -r); interfaces: $(cd /sys/class/net && ls -d vcan* 2>/dev/null | tr '\n' ' ')"
  set +e
  HDT_VCAN_IFACE=vcan0 timeout --kill-after=10 "$TIMEOUT_S" "${CTEST_CMD[@]}" "${CTEST_EXTRA[@]}"
  rc=$?
  set -e
  if [[ $rc -eq 124 || $rc -eq 137 ]]; then
    echo "vcan-run: TIMEOUT: ctest killed after ${TIMEOUT_S} s (HDT_VCAN_TIMEOUT)" >&2
    rc=124
  fi
  echo "vcan-run: native run took $(elapsed "$t0" "$(now_s)") s, ctest exit status $rc"
  return $rc
}

cleanup_native() {
  local n
  for n in "${CREATED_NATIVE[@]}"; do ip link del dev "$n" 2>/dev/null || true; done
}

# ------------------------------------------------------------------------------------------------
# User-mode Linux: the host kernel has no SocketCAN.
# ------------------------------------------------------------------------------------------------
UML_BIN=${HDT_UML_BIN:-/usr/bin/linux}

# Paths the guest reaches through hostfs although a tmpfs is mounted over their parent.
GUEST_TMPFS=(/tmp /run /dev/shm)

write_guest_init() {  # write_guest_init FILE RUN_DIR
  local file=$1 run=$2 v entry name linkopts qdisc p t
  {
    echo '#!/bin/bash'
    echo '# Generated by tools/vcan-run.sh: PID 1 of a user-mode Linux guest. Do not edit.'
    echo 'export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin'
    echo 'export HOME=/tmp/home LANG=C.UTF-8 LC_ALL=C.UTF-8 HDT_VCAN_IFACE=vcan0 HDT_UNDER_UML=1'
    # Pass through the variables that steer tests; nothing else from the host's environment.
    while IFS= read -r v; do
      case "$v" in
        HDT_VCAN_*|HDT_UML_*) ;;
        CI|TZ|HDT_*|GTEST_*|CTEST_*|UBSAN_OPTIONS|ASAN_OPTIONS|LSAN_OPTIONS)
          printf 'export %s=%q\n' "$v" "${!v}" ;;
      esac
    done < <(compgen -e)
    printf 'RUN=%q\nBUILD_DIR=%q\n' "$run" "$BUILD_DIR"
    printf 'CTEST_CMD=(' ; printf '%q ' "${CTEST_CMD[@]}" -j1 "${CTEST_EXTRA[@]}"; echo ')'
    printf 'IFACES=('; printf '%q ' "${ALL_IFACES[@]}"; echo ')'
    # Shortest first, and none below one already listed (that one brings it along).
    printf 'HOSTFS_PATHS=('
    local listed=()
    while IFS= read -r p; do
      local covered=0 q
      for q in "${listed[@]}"; do [[ $p == "$q" || $p == "$q"/* ]] && covered=1; done
      [[ $covered == 1 ]] && continue
      for t in "${GUEST_TMPFS[@]}"; do
        if [[ $p == "$t"/* ]]; then printf '%q ' "$p"; listed+=("$p"); fi
      done
    done < <(printf '%s\n' "$run" "$BUILD_DIR" "$SOURCE_DIR" | awk '{ print length($0) "\t" $0 }' | sort -n | cut -f2-)
    echo ')'
    cat <<'GUEST'
# Every program started here costs a lot under user-mode Linux (each syscall is trapped), so the
# script uses shell builtins where it can.
LOG=$RUN/ctest.log
STATUS=$RUN/status
: > "$LOG"
say() { echo "vcan-run (guest): $*" >> "$LOG"; }
finish() {  # finish STATUS
  echo "$1" > "$STATUS.tmp" && mv -f "$STATUS.tmp" "$STATUS"
  sync
  halt -f -p 2>/dev/null || poweroff -f 2>/dev/null
  echo o > /proc/sysrq-trigger
  sleep 60
}
fail() { say "FAILED: $*"; finish 125; }
is_mounted() { local _d m _r; while read -r _d m _r; do [[ $m == "$1" ]] && return 0; done < /proc/mounts; return 1; }

mount -t proc proc /proc || fail "mount /proc"
read -r UP_START _ < /proc/uptime
STEPS=""
mark() { local up; read -r up _ < /proc/uptime; STEPS+=" $1@$up"; }
mount -t sysfs sysfs /sys || fail "mount /sys"
is_mounted /dev || mount -t devtmpfs devtmpfs /dev || fail "mount /dev"
mkdir -p /dev/pts /dev/shm && mount -t devpts devpts /dev/pts || fail "mount /dev/pts"
for t in /tmp /run /dev/shm; do
  mount -t tmpfs -o mode=1777 tmpfs "$t" || fail "mount tmpfs on $t"
done
# Host directories below a tmpfs mount point (a build tree in /tmp, for example) come back via hostfs.
for p in "${HOSTFS_PATHS[@]}"; do
  is_mounted "$p" && continue
  mkdir -p "$p" && mount -t hostfs -o "$p" hostfs "$p" || fail "mount host directory $p"
done
mkdir -p "$HOME"   # on the guest's tmpfs: nothing a test writes to HOME reaches the host
mark mounts

read -r KVER < /proc/sys/kernel/osrelease
MODTREE=/usr/lib/uml/modules/$KVER
MODULES=(can can_raw can_bcm can_dev vcan vxcan sch_tbf)
# modprobe wants <root>/lib/modules/<version>: point one at the tree user-mode-linux ships.
mkdir -p /run/hdt-modules/lib/modules && ln -s "$MODTREE" "/run/hdt-modules/lib/modules/$KVER" \
  && modprobe -d /run/hdt-modules -a "${MODULES[@]}" 2>>"$LOG"
if [[ $? -ne 0 ]]; then
  say "modprobe failed; loading the modules one by one"
  for m in net/can/can.ko net/can/can-raw.ko net/can/can-bcm.ko drivers/net/can/dev/can-dev.ko \
           drivers/net/can/vcan.ko drivers/net/can/vxcan.ko net/sched/sch_tbf.ko; do
    name=${m##*/}; name=${name%.ko}; name=${name//-/_}
    [[ -d /sys/module/$name ]] && continue   # loaded or built in
    insmod "$MODTREE/kernel/$m" 2>>"$LOG" || fail "insmod $MODTREE/kernel/$m (is the user-mode-linux package complete?)"
  done
fi
mark modules
# One ip process for all links, then the qdiscs.
batch="link set dev lo up"$'\n'
for entry in "${IFACES[@]}"; do
  IFS='|' read -r name linkopts qdisc <<<"$entry"
  batch+="link add dev $name type vcan"$'\n'
  [[ -z $linkopts ]] || batch+="link set dev $name $linkopts"$'\n'
  batch+="link set dev $name up"$'\n'
done
ip -batch - <<<"$batch" 2>>"$LOG" || fail "creating the vcan interfaces (ip -batch)"
for entry in "${IFACES[@]}"; do
  IFS='|' read -r name linkopts qdisc <<<"$entry"
  [[ -z $qdisc ]] || tc qdisc replace dev "$name" root $qdisc 2>>"$LOG" || fail "tc qdisc replace dev $name root $qdisc"
done
mark interfaces
[[ -f /usr/lib/python3/dist-packages/can/__init__.py ]] || say "warning: python3-can is not installed; /usr/bin/python3 cannot import can"

mem_kib=0
while read -r key val _; do [[ $key == MemTotal: ]] && mem_kib=$val; done < /proc/meminfo
read -r overcommit < /proc/sys/vm/overcommit_memory
links=(/sys/class/net/vcan*)
say "kernel $KVER, $((mem_kib / 1024)) MiB, vm.overcommit_memory=$overcommit, interfaces: ${links[*]##*/}"
say "guest: kernel boot ${UP_START} s; uptime after each set-up step:$STEPS"
T0=$EPOCHREALTIME
cd "$BUILD_DIR" || fail "cd $BUILD_DIR"
# Also to the console (the host's console.log, written at once): survives a guest killed by the timeout.
"${CTEST_CMD[@]}" 2>&1 < /dev/null | tee -a "$LOG" > /dev/console
rc=${PIPESTATUS[0]}
T1=$EPOCHREALTIME
echo "$T0 $T1" > "$RUN/ctest.time"
finish "$rc"
GUEST
  } > "$file"
  chmod 755 "$file"
}

pick_uml_tmpdir() {  # the guest's memory is a file in TMPDIR: prefer a tmpfs with room and exec
  local need_k avail_k mem=$UML_MEM
  case "$mem" in
    *G) need_k=$(( ${mem%G} * 1024 * 1024 )) ;;
    *M) need_k=$(( ${mem%M} * 1024 )) ;;
    *K) need_k=${mem%K} ;;
    *) need_k=$(( mem / 1024 )) ;;
  esac
  if [[ -d /dev/shm && -w /dev/shm ]] && ! findmnt -no OPTIONS /dev/shm 2>/dev/null | grep -qw noexec; then
    avail_k=$(df -Pk /dev/shm | awk 'NR == 2 { print $4 }')
    if [[ ${avail_k:-0} -ge $need_k ]]; then echo /dev/shm; return; fi
  fi
  echo "$1"
}

run_uml() {
  local t0 t1 run rc uml_rc ct0 ct1 tmpd
  if [[ $SANITIZERS == *address* ]]; then
    echo "vcan-run: $BUILD_DIR is built with -fsanitize=$SANITIZERS. AddressSanitizer cannot run under" >&2
    echo "vcan-run: user-mode Linux: its x86-64 shadow layout needs addresses up to 2^47, a UML process" >&2
    echo "vcan-run: has 511 GiB (0x7fc0000000). Run this build's vcan tests on a kernel with CAN, or" >&2
    echo "vcan-run: use a build with HDT_SANITIZERS=undefined here (tools/test.sh does that)." >&2
    return 77
  fi
  [[ -x $UML_BIN ]] || die "no user-mode Linux kernel at $UML_BIN: apt-get install user-mode-linux kmod iproute2"
  ls -d /usr/lib/uml/modules/*/kernel/net/can >/dev/null 2>&1 \
    || die "no CAN modules under /usr/lib/uml/modules/*/kernel/net/can (user-mode-linux package incomplete?)"
  command -v timeout >/dev/null || die "timeout (coreutils) not found"

  run=$(mktemp -d "$BUILD_DIR/vcan-run.XXXXXX")
  UML_RUN_DIR=$run
  write_guest_init "$run/init.sh" "$run"
  tmpd=$(pick_uml_tmpdir "$run")

  echo "vcan-run: no SocketCAN on this kernel ($(uname -r)); running the vcan tests under user-mode Linux"
  echo "vcan-run: guest mem=$UML_MEM, timeout ${TIMEOUT_S} s, console log $run/console.log"
  t0=$(now_s)
  set +e
  # A clean environment: UML needs HOME (its umid directory), nothing else from ours.
  env -i HOME="$run" TMPDIR="$tmpd" PATH=/usr/bin:/bin \
    timeout --kill-after=10 "$TIMEOUT_S" "$UML_BIN" \
      "mem=$UML_MEM" root=/dev/root rootfstype=hostfs rootflags=/ rw quiet \
      "init=$run/init.sh" con=null con0=fd:0,fd:1 "umid=hdt$$" \
      < /dev/null > "$run/console.log" 2>&1
  uml_rc=$?
  set -e
  t1=$(now_s)

  if [[ -f $run/ctest.log ]]; then cat "$run/ctest.log"; fi
  if [[ $uml_rc -eq 124 || $uml_rc -eq 137 ]]; then
    echo "vcan-run: TIMEOUT: user-mode Linux killed after ${TIMEOUT_S} s (HDT_VCAN_TIMEOUT). Console tail:" >&2
    tail -n 60 "$run/console.log" >&2 || true
    cp -f "$run/ctest.log" "$BUILD_DIR/vcan-run.log" 2>/dev/null || true
    HDT_UML_KEEP=1
    return 124
  fi
  if [[ ! -f $run/status ]]; then
    echo "vcan-run: the guest ended without a result (UML exit status $uml_rc). Console tail:" >&2
    tail -n 30 "$run/console.log" >&2 || true
    HDT_UML_KEEP=1
    return 125
  fi
  rc=$(cat "$run/status")
  cp -f "$run/ctest.log" "$BUILD_DIR/vcan-run.log"
  if read -r ct0 ct1 < "$run/ctest.time" 2>/dev/null; then
    echo "vcan-run: user-mode Linux total $(elapsed "$t0" "$t1") s = ctest $(elapsed "$ct0" "$ct1") s + boot/setup/shutdown $(awk -v a="$t0" -v b="$t1" -v c="$ct0" -v d="$ct1" 'BEGIN { printf "%.1f", (b - a) - (d - c) }') s; ctest exit status $rc"
  else
    echo "vcan-run: user-mode Linux total $(elapsed "$t0" "$t1") s; exit status $rc"
  fi
  return "$rc"
}

cleanup() {
  [[ $MODE == uml ]] || cleanup_native
  if [[ -n ${UML_RUN_DIR:-} && ${HDT_UML_KEEP:-0} != 1 ]]; then rm -rf "$UML_RUN_DIR"; fi
  if [[ -n ${UML_RUN_DIR:-} && ${HDT_UML_KEEP:-0} == 1 ]]; then echo "vcan-run: kept $UML_RUN_DIR" >&2; fi
}

CREATED_NATIVE=()
UML_RUN_DIR=
trap cleanup EXIT

# Nothing to run: say so without setting anything up (ctest's own "no tests" summary line).
n_tests=$(ctest --test-dir "$BUILD_DIR" -N -L vcan "${CTEST_EXTRA[@]}" 2>/dev/null | sed -n 's/^Total Tests: *//p')
if [[ ${n_tests:-0} -eq 0 ]]; then
  echo "vcan-run: no tests labelled vcan in $BUILD_DIR"
  echo "No tests were found!!!"
  exit 0
fi

if [[ $MODE == native ]] || { [[ $MODE == auto ]] && host_has_vcan; }; then
  MODE=native
  rc=0
  run_native || rc=$?
  exit "$rc"
fi
MODE=uml
rc=0
run_uml || rc=$?
exit "$rc"
