#!/bin/bash
# hdtorquectl against a live hdtorqued and hd-vdrive (lockstep) on a vcan interface: every command,
# its effect in `status --json`, bad requests (refused, nothing changes), socket permissions,
# SIGTERM. Label vcan: run by tools/vcan-run.sh (natively or under user-mode Linux).
# usage: live_hdtorquectl_vcan.sh SOURCE_DIR BIN_DIR [IFACE]
set -u
src=$1
bin=$2
iface=${3:-${HDT_VCAN_OPS_IFACE:-vcan1}}
py=/usr/bin/python3
fail=0
err() { echo "FAIL: $*" >&2; fail=1; }
log() { echo "[$(date +%T)] $*"; }
for b in hdtorqued hd-vdrive hdtorquectl; do
  [ -x "$bin/$b" ] || { echo "$bin/$b is not built" >&2; exit 1; }
done
ip link show "$iface" >/dev/null 2>&1 || { echo "interface $iface does not exist (run under tools/vcan-run.sh)" >&2; exit 1; }

tmp=$(mktemp -d /tmp/hdt-live-XXXXXX)
chmod 0755 "$tmp"
sock=$tmp/ctl.sock
vd_pid=
d_pid=
cleanup() {
  [ -n "$d_pid" ] && kill "$d_pid" 2>/dev/null && wait "$d_pid" 2>/dev/null
  [ -n "$vd_pid" ] && kill "$vd_pid" 2>/dev/null && wait "$vd_pid" 2>/dev/null
  if [ $fail -ne 0 ]; then
    echo "--- hdtorqued log"; tail -n 40 "$tmp/daemon.log"
    echo "--- hd-vdrive log"; tail -n 20 "$tmp/vdrive.log"
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT

# The shipped configuration on $iface, lockstep, control socket in the temp dir; heartbeats 10 s
# both ways (this test is about the commands, and a starved user-mode Linux guest can go 350 ms
# without a heartbeat: the axis is then held at zero torque and no command shows in the status).
sed -e "s#interface: vcan0#interface: $iface#" \
    -e "s#path: /run/hdtorque/hdtorqued.sock#path: $sock#" \
    -e "s#lockstep: false#lockstep: true#" \
    -e "s#heartbeat_timeout_ms: 350 #heartbeat_timeout_ms: 10000 #" \
    -e "s#drive_consumer_ms: 300 #drive_consumer_ms: 10000 #" \
    "$src/config/hdtorqued.yaml" > "$tmp/hdtorqued.yaml"
grep -q "interface: $iface" "$tmp/hdtorqued.yaml" && grep -q "path: $sock" "$tmp/hdtorqued.yaml" &&
  grep -q "heartbeat_timeout_ms: 10000 " "$tmp/hdtorqued.yaml" && grep -q "drive_consumer_ms: 10000 " "$tmp/hdtorqued.yaml" ||
  { echo "could not adapt config/hdtorqued.yaml" >&2; exit 1; }

ctl() { "$bin/hdtorquectl" --socket "$sock" --timeout 20000 "$@"; }
# expect CODE CMD...: runs hdtorquectl, checks the exit code.
expect() {
  local want=$1; shift
  ctl "$@" >"$tmp/out" 2>"$tmp/err"
  local rc=$?
  [ "$rc" = "$want" ] || err "hdtorquectl $* -> exit $rc, expected $want: $(cat "$tmp/out" "$tmp/err")"
}
# Values from `status --json` of axis 0, by pattern (its key order is fixed by the renderer; no
# Python here because starting it takes seconds under user-mode Linux).
status_json() { ctl status --json 2>/dev/null; }
daemon_state() { status_json | grep -o '"daemon_state":"[a-z]*"' | cut -d'"' -f4; }
afc_kind() { grep -o '"afc":{"kind":"[a-z]*"' | head -1 | cut -d'"' -f6; }
ref_of() { grep -o '"reference":{"kind":"[a-z0-9]*","value_nm":[-0-9.e+]*' | head -1 | sed 's/.*"kind":"\([a-z0-9]*\)","value_nm":\(.*\)/\1 \2/'; }

log "start"
# Nothing running yet.
expect 3 status

"$bin/hd-vdrive" --config "$src/config/vdrive.yaml" --iface "$iface" --time-mode lockstep >"$tmp/vdrive.log" 2>&1 &
vd_pid=$!
"$bin/hdtorqued" --config "$tmp/hdtorqued.yaml" >"$tmp/daemon.log" 2>&1 &
d_pid=$!

# Wait (by attempts, not wall-clock assumptions about speed) until the axis is under control.
ready=0
for _ in $(seq 1 300); do
  if [ "$(daemon_state)" = running ]; then ready=1; break; fi
  kill -0 "$d_pid" 2>/dev/null || break
  sleep 0.2
done
[ $ready = 1 ] || { err "daemon did not reach 'running'"; exit 1; }

log "daemon running"
# ---- socket file ---------------------------------------------------------------------------------
mode=$(stat -c %a "$sock")
[ "$mode" = 660 ] || err "socket mode $mode, expected 660"

log "socket checked"
# ---- every command -------------------------------------------------------------------------------
expect 0 ping
expect 0 status
grep -q "NMT operational, CiA 402 operation enabled" "$tmp/out" || err "status text: $(cat "$tmp/out")"
expect 0 stats
grep -q "^counters:" "$tmp/out" || err "stats has no counters: $(cat "$tmp/out")"
# (histograms: shown when the daemon fills StatsReport::histograms)
expect 0 stats --json

expect 0 afc off
ok=0
for _ in $(seq 1 50); do
  [ "$(status_json | afc_kind)" = off ] && { ok=1; break; }
done
[ $ok = 1 ] || err "afc off not in status: $(status_json)"
expect 0 afc on --kind dob
expect 0 afc reset
expect 0 gain 2 50

expect 0 reference set 2.5
ok=0
for _ in $(seq 1 50); do
  r=$(status_json | ref_of)
  [ "$r" = "constant 2.5" ] && { ok=1; break; }
done
[ $ok = 1 ] || err "reference set 2.5 not reflected in status (kind and value: $r)"
expect 0 reference step --to 3 --at 0.1
expect 0 reference sine --amplitude 1 --frequency 2 --offset 2
expect 0 reference gravity
expect 0 reference eq14
expect 0 reference config

expect 0 record start "$tmp/rec.csv"
sleep 1
expect 0 record stop
[ -s "$tmp/rec.csv" ] || err "recording produced no file"
head -1 "$tmp/rec.csv" 2>/dev/null | grep -q '^t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm' ||
  err "recording header: $(head -1 "$tmp/rec.csv" 2>/dev/null)"
expect 0 fault reset

log "commands done"
# ---- bad requests change nothing ----------------------------------------------------------------
expect 0 reference set 1.5
for _ in $(seq 1 50); do [ "$(status_json | ref_of)" = "constant 1.5" ] && break; done
j=$(status_json)
before="$(ref_of <<<"$j") $(afc_kind <<<"$j")"
[ "$before" = "constant 1.5 dob" ] || err "state before the bad requests: '$before'"
expect 2 reference set nan
expect 2 reference set 9000           # far beyond the axis' torque limit
expect 2 gain 3 10                    # harmonic 3 is not configured
expect 2 gain 2 300                   # the AFC loop would be unstable (afc_stability.h)
grep -q "gain 300 for harmonic 2 on axis 0 refused: AFC loop .*largest stable gain" "$tmp/err" ||
  err "gain 300 refusal does not name the bound: $(cat "$tmp/err")"
expect 2 afc off --axis 7             # no such axis
expect 2 reference set 1 --axis 7
expect 1 record start /proc/no-such-dir/x.csv
# Raw requests the client would refuse to send: truncated, oversized, malformed, a NUL byte.
"$py" - "$sock" >"$tmp/raw.out" 2>&1 <<'EOF'
import socket, sys
def ask(data):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.connect(sys.argv[1])
    try:
        s.sendall(data)
        s.shutdown(socket.SHUT_WR)
    except OSError:
        pass
    out = b""
    while True:
        try:
            b = s.recv(4096)
        except ConnectionResetError:
            break
        if not b:
            break
        out += b
    s.close()
    return out.decode(errors="replace").splitlines()[-1] if out else "<nothing>"
print("truncated", ask(b"afc off"))
print("oversized", ask(b"afc off" + b" " * 5000 + b"\n"))
print("malformed", ask(b"afc sideways\n"))
print("nul", ask(b"afc off\x00\n"))
EOF
grep -q '^truncated ERR malformed' "$tmp/raw.out" || err "truncated request: $(cat "$tmp/raw.out")"
grep -q '^oversized ERR toolong' "$tmp/raw.out" || err "oversized request: $(cat "$tmp/raw.out")"
grep -q '^malformed ERR malformed' "$tmp/raw.out" || err "malformed request: $(cat "$tmp/raw.out")"
grep -q '^nul ERR malformed' "$tmp/raw.out" || err "request with NUL: $(cat "$tmp/raw.out")"
j=$(status_json)
after="$(ref_of <<<"$j") $(afc_kind <<<"$j")"
[ "$before" = "$after" ] || err "bad requests changed the state: $before -> $after"

log "bad requests done"
# ---- another user ---------------------------------------------------------------------------------
if [ "$(id -u)" = 0 ] && command -v setpriv >/dev/null; then
  cp "$bin/hdtorquectl" "$tmp/hdtorquectl" && chmod 0755 "$tmp/hdtorquectl"   # the build tree may be private
  setpriv --reuid=65534 --regid=65534 --clear-groups "$tmp/hdtorquectl" --socket "$sock" status >"$tmp/out" 2>"$tmp/err"
  rc=$?
  [ $rc = 4 ] || err "user nobody: exit $rc, expected 4: $(cat "$tmp/err")"
  grep -q "permission denied" "$tmp/err" || err "user nobody: message: $(cat "$tmp/err")"
fi

log "permissions done"
# ---- SIGTERM: exit 0, socket gone, "not running" ----------------------------------------------------
kill -TERM "$d_pid"
wait "$d_pid"
rc=$?
d_pid=
[ $rc = 0 ] || err "hdtorqued exit status after SIGTERM: $rc"
[ -e "$sock" ] && err "socket $sock left behind"
expect 3 status

[ $fail = 0 ] && echo "live hdtorquectl checks passed on $iface"
exit $fail
