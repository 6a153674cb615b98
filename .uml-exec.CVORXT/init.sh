#!/bin/bash
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
export HOME=/root LANG=C.UTF-8 LC_ALL=C.UTF-8 HDT_UNDER_UML=1
RUN=/work/wt/inst/.uml-exec.CVORXT
WORKDIR=/work/wt/inst
SCRIPT=/work/wt/inst/tools/arm-demo.sh
ARGS=(--inner --build-dir /work/wt/inst/build --out /work/wt/inst/out/arm --cycles 2000 )
IFACES=(vcan0 vcan1 vcan2 vcan3 )
finish() { echo "$1" > "$RUN/status.tmp" && mv -f "$RUN/status.tmp" "$RUN/status"; sync; halt -f -p 2>/dev/null || poweroff -f; sleep 60; }
fail() { echo "uml-exec (guest): $*" >> "$RUN/out.log"; finish 125; }
mount -t proc proc /proc || fail "mount /proc"
mount -t sysfs sysfs /sys || fail "mount /sys"
mountpoint -q /dev || mount -t devtmpfs devtmpfs /dev || true
mkdir -p /dev/pts /dev/shm && mount -t devpts devpts /dev/pts || true
[[ -e /dev/fd ]] || ln -s /proc/self/fd /dev/fd
for t in /tmp /run /dev/shm; do mount -t tmpfs -o mode=1777 tmpfs "$t" || fail "tmpfs $t"; done
for p in "$RUN" "$WORKDIR" "$(dirname "$SCRIPT")"; do
  case "$p" in /tmp|/tmp/*|/run/*|/dev/shm/*) { mkdir -p "$p"; mount -t hostfs -o "$p" hostfs "$p"; } || fail "hostfs $p" ;; esac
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
