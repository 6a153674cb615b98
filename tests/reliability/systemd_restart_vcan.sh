#!/bin/bash
# The shipped unit under a real systemd: systemd/hdtorqued.service is started by systemd 252 running
# as PID 1 of its own PID and mount namespace, hdtorqued's main process is killed with SIGKILL, and
# systemd's Restart=on-failure must bring the service back to control of hd-vdrive on vcan0 without
# any manual step. Then: an invalid configuration (ExecStartPre=--check-config exits 2) and what
# systemd does with it, and `systemctl stop` (exit 0, unit inactive, drive pre-operational).
#
#   systemd_restart_vcan.sh SOURCE_DIR BIN_DIR
#
# Needs root, vcan0 and a kernel where it can make namespaces: run it in the user-mode Linux guest
# of tools/vcan-run.sh (through the vcan test MasterRestartSystemd.*). Nothing reaches the host's
# files: the namespace's root is remounted read-only, and /run, /var/lib, /var/log, /tmp are fresh
# tmpfs. systemd sees only the units written here (SYSTEMD_UNIT_PATH, no generators): the unit under
# test, sed-edited for the binary and configuration paths only, a drop-in that sends its output to a
# file (there is no journald), and empty targets it orders itself after. systemd logs to the guest's
# kernel log (dmesg), which the test prints for the restart and the start limit. The user `hdtorque` is
# added to copies of /etc/passwd and /etc/group bind-mounted in the namespace.
# Exit status: 0 passed, 1 failed, 77 cannot run here (reason printed).
set -u
src=${1:?usage: systemd_restart_vcan.sh SOURCE_DIR BIN_DIR}
bin=${2:?usage: systemd_restart_vcan.sh SOURCE_DIR BIN_DIR}
iface=vcan0

skip() { echo "SKIP: $*"; exit 77; }
if [[ ${HDT_SD_INSIDE:-} != 1 ]]; then
  [[ $(id -u) -eq 0 ]] || skip "needs root (runs inside the user-mode Linux guest)"
  [[ -d /sys/class/net/$iface ]] || skip "$iface does not exist (run through tools/vcan-run.sh)"
  [[ -x /lib/systemd/systemd ]] || skip "no /lib/systemd/systemd"
  [[ $(cat /proc/1/comm 2>/dev/null) != systemd ]] || skip "PID 1 is systemd already: use the real one"
  for p in hdtorqued hdtorquectl hd-vdrive; do [[ -x $bin/$p ]] || skip "$bin/$p is not built"; done
  unshare --mount true 2>/dev/null || skip "cannot make a mount namespace here"
  # Everything below in a private mount namespace.
  exec env HDT_SD_INSIDE=1 unshare --mount --propagation private /bin/bash "$0" "$@"
fi

fail=0
err() { echo "FAIL: $*"; fail=1; }
note() { echo "[systemd-restart] $*"; }
now_ms() { date +%s%3N; }

# ---- the namespace: read-only root, fresh tmpfs where anything is written ----
mount -o remount,bind,ro / || { echo "FAIL: cannot make / read-only in the namespace"; exit 1; }
# Copies of what the test needs, where neither the masks below nor the unit's PrivateTmp= and
# ProtectHome= hide them: the checkout may live under /tmp, /run, /home or /root (a CI runner's
# clone in /tmp, say). /usr/local becomes a tmpfs of the namespace; the host's is untouched.
mount -t tmpfs -o mode=755 tmpfs /usr/local || { echo "FAIL: tmpfs /usr/local"; exit 1; }
stage=/usr/local/share/hdt-test
mkdir -p /usr/local/sbin "$stage/systemd" "$stage/config/scenarios" || { echo "FAIL: mkdir in /usr/local"; exit 1; }
cp "$bin/hdtorqued" "$bin/hdtorquectl" "$bin/hd-vdrive" /usr/local/sbin/ &&
  cp "$src/systemd/hdtorqued.service" "$stage/systemd/" &&
  cp "$src/config/hdtorqued-demo.yaml" "$src/config/hdtorqued-demo-vdrive.yaml" "$stage/config/" &&
  cp "$src/config/scenarios/quasi_constant.yaml" "$stage/config/scenarios/" ||
  { echo "FAIL: cannot copy the programs and files of $src / $bin into the namespace"; exit 1; }
src=$stage bin=/usr/local/sbin
for d in /run /tmp /var/lib /var/log; do mount -t tmpfs -o mode=755 tmpfs "$d" || { echo "FAIL: tmpfs $d"; exit 1; }; done
chmod 1777 /tmp
w=/run/hdt-sd
mkdir -p "$w/units/hdtorqued.service.d"
cp /etc/passwd "$w/passwd"; cp /etc/group "$w/group"
echo "hdtorque:x:977:977:hdtorque:/var/lib/hdtorque:/usr/sbin/nologin" >> "$w/passwd"
echo "hdtorque:x:977:" >> "$w/group"
mount --bind "$w/passwd" /etc/passwd && mount --bind "$w/group" /etc/group || { echo "FAIL: bind passwd/group"; exit 1; }

# ---- units ----
for t in sysinit basic shutdown network multi-user hdt-sd; do
  printf '[Unit]\nDescription=%s (test)\n' "$t" > "$w/units/$t.target"
done
printf '[Unit]\nDescription=no network manager in the test\n[Service]\nExecStart=/bin/true\n' > "$w/units/systemd-networkd.service"
sed -e "s#/usr/sbin/hdtorqued#$bin/hdtorqued#g" -e "s#/etc/hdtorque/hdtorqued.yaml#$w/hdtorqued.yaml#g" \
  "$src/systemd/hdtorqued.service" > "$w/units/hdtorqued.service"
cat > "$w/units/hdtorqued.service.d/test-output.conf" <<EOF
[Service]
StandardOutput=append:$w/hdtorqued.log
StandardError=inherit
EOF

# The demo configuration (lockstep against hd-vdrive) with the paths of a systemd installation.
sed -e "s#/tmp/hdtorqued-demo.sock#/run/hdtorque/hdtorqued.sock#" \
    -e "s#file: out/demo/telemetry.csv#file: /var/log/hdtorque/telemetry.csv#" \
    -e "s#drive_consumer_ms: 10000#drive_consumer_ms: 1000#" \
    "$src/config/hdtorqued-demo.yaml" > "$w/hdtorqued.yaml"
grep -q /run/hdtorque/hdtorqued.sock "$w/hdtorqued.yaml" || err "test bug: control socket path not replaced"
grep -q /var/log/hdtorque/telemetry.csv "$w/hdtorqued.yaml" || err "test bug: telemetry path not replaced"
grep -q "drive_consumer_ms: 1000 " "$w/hdtorqued.yaml" || err "test bug: drive consumer time not replaced"
chmod 644 "$w/hdtorqued.yaml"

# ---- the drive and a capture of the bus ----
sed -e 's/plant_start: first_sync/plant_start: enable/' \
  "$src/config/hdtorqued-demo-vdrive.yaml" > "$w/vdrive.yaml"
# A 4 MiB receive buffer: a starved guest may not schedule candump for seconds while the bus runs
# at 1 kHz, and the default buffer then drops frames; -d says so in the log when it still does.
candump -L -d -r 4194304 "$iface" > "$w/candump.log" 2>&1 &
cpid=$!
"$bin/hd-vdrive" --config "$w/vdrive.yaml" --iface "$iface" --scenario "$src/config/scenarios/quasi_constant.yaml" \
  --control-socket "$w/vdrive.sock" > "$w/vdrive.log" 2>&1 &
vpid=$!

# ---- systemd as PID 1 of a new PID namespace ----
export SYSTEMD_UNIT_PATH=$w/units SYSTEMD_GENERATOR_PATH=/nonexistent SYSTEMD_ENVIRONMENT_GENERATOR_PATH=/nonexistent
container=hdtorque-test unshare --pid --fork --mount-proc /lib/systemd/systemd --system --unit=hdt-sd.target \
  --log-target=kmsg --log-level=info > "$w/systemd.out" 2>&1 &
upid=$!
sdpid=""
for _ in $(seq 1 600); do
  sdpid=$(pgrep -P "$upid" 2>/dev/null | head -1)
  [[ -n $sdpid && -S /run/systemd/private ]] && break
  sleep 0.1
done
cleanup() {
  [[ -n $sdpid ]] && kill -KILL "$sdpid" 2>/dev/null
  kill "$vpid" "$cpid" 2>/dev/null
  wait 2>/dev/null
}
trap cleanup EXIT
[[ -S /run/systemd/private ]] || { echo "FAIL: systemd did not come up"; cat "$w/systemd.out"; dmesg | tail -30; exit 1; }
sctl() { nsenter --mount --pid --target "$sdpid" systemctl --no-pager "$@"; }
prop() { sctl show -p "$1" --value hdtorqued.service; }
dump() {
  echo "---- systemctl status ----"; sctl status hdtorqued.service 2>&1 | head -30
  echo "---- systemd (PID 1) log ----"; tail -20 "$w/systemd.out"; dmesg 2>/dev/null | grep 'systemd\[1\]' | tail -40
  echo "---- hdtorqued output ----"; tail -60 "$w/hdtorqued.log"
  echo "---- hd-vdrive ----"; tail -20 "$w/vdrive.log"
}
status_state() {
  "$bin/hdtorquectl" --socket /run/hdtorque/hdtorqued.sock --timeout 10000 status --json 2>/dev/null |
    sed -n 's/.*"daemon_state":"\([a-z]*\)".*/\1/p'
}
# Frames of the capture after line N: "COUNT" of torque RPDOs (0x201, torque bytes not 0000).
torque_rpdos_after() {
  tail -n +"$1" "$w/candump.log" | awk '{ split($3, f, "#") } f[1] == "201" && length(f[2]) == 8 && substr(f[2], 5, 4) != "0000" { n++ } END { print n + 0 }'
}
lines() { wc -l < "$w/candump.log"; }

note "systemd $(nsenter --mount --pid --target "$sdpid" systemctl --version | head -1 | cut -d' ' -f2) is PID 1 of its namespace; starting hdtorqued.service"
t0=$(now_ms)
if ! sctl start hdtorqued.service; then err "systemctl start failed"; dump; exit 1; fi
note "started (READY=1) after $(( $(now_ms) - t0 )) ms; MainPID $(prop MainPID), $(prop StatusText)"
pid1=$(prop MainPID)
for _ in $(seq 1 300); do [[ $(torque_rpdos_after 1) -gt 300 ]] && break; sleep 0.1; done
[[ $(torque_rpdos_after 1) -gt 300 ]] || err "no control after the start ($(torque_rpdos_after 1) torque RPDOs)"
[[ $(status_state) == running ]] || err "hdtorquectl status: '$(status_state)', expected running"
[[ $(prop NRestarts) == 0 ]] || err "NRestarts $(prop NRestarts) before the kill"

# ---- SIGKILL the main process: systemd restarts it (Restart=on-failure, RestartSec=2s) ----
mark=$(lines)
tk=$(now_ms)
note "SIGKILL to the main process $pid1"
sctl kill --kill-who=main --signal=SIGKILL hdtorqued.service || err "systemctl kill failed"
restarted=0
last=""
for _ in $(seq 1 1200); do
  # One systemctl call per poll (each takes a while in the guest); every change of state is printed.
  st=$(sctl show -p ActiveState -p SubState -p MainPID -p NRestarts -p Result -p ExecMainCode -p ExecMainStatus hdtorqued.service | tr '\n' ' ')
  [[ $st != "$last" ]] && note "$(( $(now_ms) - tk )) ms: $st"
  last=$st
  pid2=$(sed -n 's/.*MainPID=\([0-9]*\).*/\1/p' <<< "$st")
  if [[ $st == *ActiveState=active* && $st == *SubState=running* && $st != *NRestarts=0* && $pid2 != 0 && $pid2 != "$pid1" ]]; then
    restarted=1; break
  fi
  sleep 0.1
done
ta=$(now_ms)
if [[ $restarted -ne 1 ]]; then
  err "systemd did not restart the service (NRestarts $(prop NRestarts), $(prop ActiveState)/$(prop SubState))"; dump; exit 1
fi
note "restarted by systemd: NRestarts $(prop NRestarts), new MainPID $pid2, active (READY=1 again) $(( ta - tk )) ms after the kill"
note "what systemd logged about the unit:"
dmesg 2>/dev/null | grep 'hdtorqued' | tail -n 25 | sed 's/^/    /'
# More than one restart means an attempt after the kill ended too: say how (systemd's Result per
# attempt: 'watchdog' = WatchdogSec=2s passed without WATCHDOG=1, 'timeout' = TimeoutStartSec=60,
# 'exit-code' = the daemon or its ExecStartPre= failed; the daemon's own output is in the dump).
nr=$(prop NRestarts)
echo "[measured] systemd_restart_nrestarts_after_one_kill = $nr"
if [[ $nr -gt 1 ]]; then
  note "systemd needed $nr restarts for one kill; how each attempt ended (systemd's log):"
  dmesg 2>/dev/null | grep 'hdtorqued.service' | grep -E "Failed with result|Watchdog timeout|timed out|process exited|Killing process" | sed 's/^/    /'
  echo "---- hdtorqued output of the attempts ----"; tail -n 40 "$w/hdtorqued.log"
fi
for _ in $(seq 1 300); do [[ $(torque_rpdos_after "$mark") -gt 300 ]] && break; sleep 0.1; done
[[ $(torque_rpdos_after "$mark") -gt 300 ]] || err "no control after the restart"
tail -n +"$mark" "$w/candump.log" | grep -q ' 081#3081' && note "the drive's heartbeat consumer timed out (EMCY 0x8130) before the restart" ||
  err "no EMCY 0x8130 from the drive after the kill (RestartSec=2s is longer than its 1 s consumer time)"
[[ $(status_state) == running ]] || err "hdtorquectl status after the restart: '$(status_state)'"
# Measured from the capture: SYNCs from the new process's first SYNC to its first torque RPDO, and
# the wall time (user-mode Linux: not real) from the kill to that RPDO.
tail -n +"$mark" "$w/candump.log" | awk -v tk="$tk" '
  { t = substr($1, 2, length($1) - 2); split($3, f, "#"); id = f[1]; d = f[2] }
  id == "000" && d == "0101" { started = 1 }
  started && id == "080" && length(d) <= 2 { syncs++ }  # with or without a counter byte
  started && id == "201" && length(d) == 8 && substr(d, 5, 4) != "0000" {
    # candump -L stamps (s) and the kill time tk (now_ms, ms) are both wall clock since the epoch.
    printf "[measured] systemd_restart_syncs_first_sync_to_first_torque_rpdo = %d\n", syncs
    printf "[measured] systemd_restart_ms_kill_to_first_torque_rpdo = %.0f\n", t * 1000 - tk
    exit }'
grep -q "kept as /var/log/hdtorque/telemetry.csv.1" "$w/hdtorqued.log" || err "the killed run's telemetry was not kept"
[[ -s /var/log/hdtorque/telemetry.csv.1 ]] || err "/var/log/hdtorque/telemetry.csv.1 missing or empty"

# ---- an invalid configuration: ExecStartPre (--check-config) exits 2 ----
cp "$w/hdtorqued.yaml" "$w/good.yaml"
sed -i 's/period_us: 1000 /period_us: -5 /' "$w/hdtorqued.yaml"
grep -q 'period_us: -5' "$w/hdtorqued.yaml" || err "test bug: config not broken"
n0=$(prop NRestarts)
note "configuration made invalid; SIGKILL to the main process $(prop MainPID)"
sctl kill --kill-who=main --signal=SIGKILL hdtorqued.service
for _ in $(seq 1 900); do [[ $(prop ActiveState) == failed ]] && break; sleep 0.1; done
note "after the kill with an invalid configuration: $(prop ActiveState)/$(prop SubState), Result=$(prop Result), NRestarts $n0 -> $(prop NRestarts), ExecStartPre status: $(prop ExecStartPre | sed -n 's/.*status=\([0-9]*\).*/\1/p')"
[[ $(prop ActiveState) == failed ]] || err "the unit did not end failed with an invalid configuration"
note "what systemd logged about it:"
dmesg 2>/dev/null | grep 'hdtorqued' | grep -v 'Consumed' | tail -n 14 | sed 's/^/    /'
grep -q 'cycle.period_us' "$w/hdtorqued.log" || err "the invalid key is not in the service's output"
# The start limit (StartLimitBurst=3 in StartLimitIntervalSec=120) has been reached or the restart
# was prevented; either way the drive is not cycled. Re-arm and start with the good configuration.
cp "$w/good.yaml" "$w/hdtorqued.yaml"
sctl reset-failed hdtorqued.service
mark=$(lines)
sctl start hdtorqued.service || { err "start after reset-failed"; dump; }
for _ in $(seq 1 300); do [[ $(torque_rpdos_after "$mark") -gt 300 ]] && break; sleep 0.1; done
[[ $(torque_rpdos_after "$mark") -gt 300 ]] || err "no control after reset-failed and start"

# ---- systemctl stop: exit 0, inactive (not failed), the drive left pre-operational ----
mark=$(lines)
sctl stop hdtorqued.service
note "after systemctl stop: $(prop ActiveState), Result=$(prop Result), ExecMainStatus=$(prop ExecMainStatus)"
[[ $(prop ActiveState) == inactive ]] || err "not inactive after stop: $(prop ActiveState)"
[[ $(prop ExecMainStatus) == 0 ]] || err "main process exit status $(prop ExecMainStatus) after stop, expected 0"
# The frame is on the bus before the unit is inactive; candump (one more process of a loaded guest,
# it writes every frame as it reads it) may get to it later: wait for it up to 15 s instead of a
# fixed 0.5 s, which one CI run outran while the daemon had logged "NMT pre-operational".
nmt_seen=0
for _ in $(seq 1 150); do
  tail -n +"$mark" "$w/candump.log" | grep -q ' 000#8001$' && { nmt_seen=1; break; }
  sleep 0.1
done
[[ $nmt_seen == 1 ]] || err "no NMT pre-operational to node 1 at stop (15 s after the unit stopped)$(grep -m1 DROPCOUNT "$w/candump.log" | sed 's/^/; candump: /')"
grep -q 'NMT pre-operational not sent' "$w/hdtorqued.log" && err "the service could not send NMT pre-operational"

if [[ $fail -ne 0 ]]; then dump; exit 1; fi
note "passed"
exit 0
