#!/bin/bash
# Checks systemd/hdtorqued.service with `systemd-analyze verify` (ExecStart pointed at a built
# binary), its `systemd-analyze security` exposure against a threshold, the directives the
# service relies on, the sysusers.d file (applied to an empty root) and the networkd examples.
# usage: check_systemd_unit.sh SOURCE_DIR BINARY [MAX_EXPOSURE]
set -u
src=$1
bin=$2
max_exposure=${3:-2.0}
fail=0
err() { echo "FAIL: $*" >&2; fail=1; }

command -v systemd-analyze >/dev/null || { echo "systemd-analyze is not installed" >&2; exit 1; }
[ -x "$bin" ] || { echo "binary $bin does not exist (build it first)" >&2; exit 1; }
tmp=$(mktemp -d /tmp/hdt-unit-XXXXXX)
trap 'rm -rf "$tmp"' EXIT

unit=$tmp/hdtorqued.service
sed "s#/usr/sbin/hdtorqued#$bin#g" "$src/systemd/hdtorqued.service" > "$unit"

# 1. verify: no output at all (warnings about unknown or misplaced directives count as failures).
out=$(systemd-analyze verify --man=no "$unit" 2>&1)
rc=$?
if [ $rc -ne 0 ] || [ -n "$out" ]; then err "systemd-analyze verify (rc $rc): $out"; fi
# ... and it must be able to fail: a typo is reported.
sed 's/^NoNewPrivileges=yes/NoNewPrivileeges=yes/' "$unit" > "$tmp/typo.service"
out=$(systemd-analyze verify --man=no "$tmp/typo.service" 2>&1)
case "$out" in *NoNewPrivileeges*) ;; *) err "verify did not report a misspelt directive: $out" ;; esac

# 2. security exposure.
sec=$(systemd-analyze security --offline=yes "$unit" 2>&1)
score=$(printf '%s\n' "$sec" | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
echo "systemd-analyze security exposure: ${score:-?} (threshold $max_exposure)"
if [ -z "$score" ]; then err "no exposure score in: $sec"; fi
if [ -n "$score" ] && awk -v s="$score" -v m="$max_exposure" 'BEGIN { exit !(s > m) }'; then
  err "exposure $score > $max_exposure"
fi

# 3. directives the service and the daemon rely on.
need() { grep -qx -- "$1" "$unit" || err "unit lacks '$1'"; }
need 'Type=notify'
need 'NotifyAccess=main'
need 'WatchdogSec=2s'
need 'Restart=on-failure'
need 'RestartPreventExitStatus=2'
need 'User=hdtorque'
need 'Group=hdtorque'
need 'RuntimeDirectory=hdtorque'
need 'RuntimeDirectoryMode=0750'
need 'LimitRTPRIO=95'
need 'LimitMEMLOCK=infinity'
need 'NoNewPrivileges=yes'
need 'ProtectSystem=strict'
need 'ProtectHome=yes'
need 'PrivateTmp=yes'
need 'RestrictAddressFamilies=AF_CAN AF_UNIX'
need 'CapabilityBoundingSet='
need 'RestrictRealtime=no'
need 'SystemCallFilter=@system-service'
grep -q '^ExecStart='"$bin"' --config /etc/hdtorque/hdtorqued.yaml$' "$unit" || err "ExecStart does not run $bin --config /etc/hdtorque/hdtorqued.yaml"
grep -q '^PrivateUsers=' "$unit" && err "PrivateUsers= breaks SO_PEERCRED checks of the control socket"

# 3b. Restart policy against the daemon's exit codes (daemon/hdtorqued/main.cpp, docs/operations.md):
# 0 clean stop (not restarted), 1 fatal start-up error (restarted), 2 invalid configuration (not
# restarted by RestartPreventExitStatus=2 when the main process returns it; ExecStartPre returns it
# first, which the start limit then stops). A persistent fast failure must reach the start limit:
# StartLimitBurst x RestartSec < StartLimitIntervalSec. The watchdog must fit in the start timeout.
val() { sed -n "s/^$1=//p" "$unit" | tail -1; }
secs() { case "$1" in *ms) awk -v v="${1%ms}" 'BEGIN { print v / 1000 }' ;; *min) echo $(( ${1%min} * 60 )) ;; *s) echo "${1%s}" ;; *) echo "$1" ;; esac; }
need 'StartLimitIntervalSec=120'
need 'StartLimitBurst=3'
need 'RestartSec=2s'
rs=$(secs "$(val RestartSec)"); sli=$(secs "$(val StartLimitIntervalSec)"); slb=$(val StartLimitBurst)
wd=$(secs "$(val WatchdogSec)"); tss=$(secs "$(val TimeoutStartSec)")
awk -v b="$slb" -v r="$rs" -v i="$sli" 'BEGIN { exit !(b * r < i) }' ||
  err "StartLimitBurst=$slb x RestartSec=$rs s >= StartLimitIntervalSec=$sli s: a persistent failure would restart forever"
awk -v w="$wd" -v t="$tss" 'BEGIN { exit !(w > 0 && w < t) }' || err "WatchdogSec=$wd s not below TimeoutStartSec=$tss s"
if [ "$(basename "$bin")" = hdtorqued ]; then
  printf 'cycle:\n  period_us: -5\n' > "$tmp/bad.yaml"
  "$bin" --check-config "$tmp/bad.yaml" >/dev/null 2>&1; rc=$?
  [ $rc -eq 2 ] || err "--check-config of an invalid file exited $rc, RestartPreventExitStatus= expects 2"
  "$bin" --config "$tmp/bad.yaml" >/dev/null 2>&1; rc=$?
  [ $rc -eq 2 ] || err "--config with an invalid file exited $rc, RestartPreventExitStatus= expects 2"
  sed "s#/tmp/hdtorqued-demo.sock#$tmp/ctl.sock#; s#file: out/demo/telemetry.csv#file: \"\"#" \
    "$src/config/hdtorqued-demo.yaml" > "$tmp/ok.yaml"
  "$bin" --config "$tmp/ok.yaml" --iface hdtnone0 >"$tmp/noiface.log" 2>&1; rc=$?
  [ $rc -eq 1 ] || err "a missing CAN interface exited $rc, expected 1 (restarted by Restart=on-failure): $(cat "$tmp/noiface.log")"
  grep -q hdtnone0 "$tmp/noiface.log" || err "the missing interface is not named: $(cat "$tmp/noiface.log")"
fi

# 3c. The template hdtorqued@.service: verifies (as an instance), runs --instance %i on
# /etc/hdtorque/%i.yaml, keeps the shared runtime directory when one instance stops, same exposure.
tunit=$tmp/hdtorqued@.service
sed "s#/usr/sbin/hdtorqued#$bin#g" "$src/systemd/hdtorqued@.service" > "$tunit"
ln -s "$tunit" "$tmp/hdtorqued@can1.service"
out=$(systemd-analyze verify --man=no "$tmp/hdtorqued@can1.service" 2>&1)
rc=$?
if [ $rc -ne 0 ] || [ -n "$out" ]; then err "systemd-analyze verify hdtorqued@can1 (rc $rc): $out"; fi
grep -qx "ExecStart=$bin --instance %i --config /etc/hdtorque/%i.yaml" "$tunit" || err "template ExecStart: $(grep ^ExecStart= "$tunit")"
grep -qx "ExecStartPre=$bin --check-config /etc/hdtorque/%i.yaml" "$tunit" || err "template ExecStartPre: $(grep ^ExecStartPre= "$tunit")"
for d in 'RuntimeDirectory=hdtorque' 'RuntimeDirectoryPreserve=yes' 'User=hdtorque' 'Type=notify' 'RestartPreventExitStatus=2'; do
  grep -qx -- "$d" "$tunit" || err "template lacks '$d'"
done
grep -qx 'RuntimeDirectoryPreserve=yes' "$unit" || err "hdtorqued.service would remove the instances' sockets (no RuntimeDirectoryPreserve=yes)"
# Apart from the instance lines, the template is the single-bus unit (no hardening lost).
diff <(grep -v -e '^#' -e '^$' -e '^Description=' -e '^ExecStart' "$unit") \
     <(grep -v -e '^#' -e '^$' -e '^Description=' -e '^ExecStart' "$tunit") >"$tmp/unit.diff" ||
  err "template and hdtorqued.service differ beyond Description/ExecStart: $(cat "$tmp/unit.diff")"
tsec=$(systemd-analyze security --offline=yes "$tunit" 2>&1 | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
[ "$tsec" = "$score" ] || err "template exposure ${tsec:-?} differs from the unit's $score"

# 4. sysusers.d: applied to an empty root it creates user and group hdtorque.
mkdir -p "$tmp/root/etc"
if ! systemd-sysusers --root="$tmp/root" "$src/systemd/hdtorque.sysusers" >"$tmp/sysusers.log" 2>&1; then
  err "systemd-sysusers failed: $(cat "$tmp/sysusers.log")"
fi
grep -q '^hdtorque:x:[0-9]*:[0-9]*:.*:/var/lib/hdtorque:/usr/sbin/nologin$' "$tmp/root/etc/passwd" 2>/dev/null || err "sysusers did not create user hdtorque"
grep -q '^hdtorque:x:[0-9]*:' "$tmp/root/etc/group" 2>/dev/null || err "sysusers did not create group hdtorque"

# 5. systemd-networkd examples.
nd=$src/systemd/networkd
grep -qx 'Name=can0' "$nd/80-can0.network" || err "80-can0.network does not match can0"
grep -qx 'BitRate=1M' "$nd/80-can0.network" || err "80-can0.network: no BitRate=1M"
grep -q '^RestartSec=[1-9]' "$nd/80-can0.network" || err "80-can0.network: no automatic bus-off restart"
grep -qx '\[CAN\]' "$nd/80-can0.network" || err "80-can0.network: no [CAN] section"
grep -qx 'Kind=vcan' "$nd/80-vcan0.netdev" || err "80-vcan0.netdev: not Kind=vcan"
grep -qx 'Name=vcan0' "$nd/80-vcan0.network" || err "80-vcan0.network does not match vcan0"

[ $fail -eq 0 ] && echo "unit, sysusers and networkd checks passed"
exit $fail
