#!/bin/bash
# `cmake --install` into a temporary prefix, and with DESTDIR for prefix /usr (the Debian layout);
# checks the files, that the installed unit verifies against the installed binary, and that the
# installed configuration is valid for the installed daemon.
# usage: check_install.sh SOURCE_DIR BUILD_DIR "PROGRAMS IN bin" "PROGRAMS IN sbin"
set -u
src=$1
build=$2
bin_progs=$3
sbin_progs=$4
fail=0
err() { echo "FAIL: $*" >&2; fail=1; }
tmp=$(mktemp -d /tmp/hdt-install-XXXXXX)
trap 'rm -rf "$tmp"' EXIT

# ---- 1. a private prefix: everything below it ---------------------------------------------------
p=$tmp/prefix
if ! cmake --install "$build" --prefix "$p" >"$tmp/install.log" 2>&1; then
  cat "$tmp/install.log" >&2
  echo "cmake --install failed (are all targets built? cmake --build $build)" >&2
  exit 1
fi
for prog in $bin_progs; do [ -x "$p/bin/$prog" ] || err "$p/bin/$prog missing or not executable"; done
for prog in $sbin_progs; do [ -x "$p/sbin/$prog" ] || err "$p/sbin/$prog missing or not executable"; done
unit=$p/lib/systemd/system/hdtorqued.service
[ -f "$unit" ] || err "unit not installed at $unit"
tunit=$p/lib/systemd/system/hdtorqued@.service
[ -f "$tunit" ] || err "template unit not installed at $tunit"
[ -f "$tunit" ] && { grep -q "^ExecStart=$p/sbin/hdtorqued --instance %i --config $p/etc/hdtorque/%i.yaml\$" "$tunit" ||
  err "installed template's ExecStart not rewritten to the prefix: $(grep ^ExecStart= "$tunit")"; }
[ -f "$p/lib/sysusers.d/hdtorque.conf" ] || err "sysusers.d file missing"
[ -f "$p/etc/hdtorque/hdtorqued.yaml" ] || err "configuration missing in $p/etc/hdtorque"
grep -q 'interface: can0' "$p/etc/hdtorque/hdtorqued.yaml" || err "installed configuration is not for can0"
# Zero torque and the AFC off until the user chooses (test_daemon_config loads the same file).
grep -q '^      type: constant$' "$p/etc/hdtorque/hdtorqued.yaml" || err "installed configuration's reference is not constant"
grep -q '^        mode: off ' "$p/etc/hdtorque/hdtorqued.yaml" || err "installed configuration's AFC is not off"
[ -f "$p/lib/systemd/network/80-can0.link" ] || err "80-can0.link not installed in $p/lib/systemd/network"
[ -x "$p/share/hdtorque/plot_bode.py" ] || err "plot_bode.py not installed in $p/share/hdtorque"
for f in 80-can0.network 80-can0.link 80-vcan0.netdev 80-vcan0.network; do
  [ -f "$p/share/hdtorque/examples/systemd-networkd/$f" ] || err "networkd example $f missing"
done
for f in "$src"/config/*.yaml; do
  [ -f "$p/share/hdtorque/examples/$(basename "$f")" ] || err "example config $(basename "$f") missing"
done
for f in "$src"/config/*.eds; do
  [ -e "$f" ] || continue
  [ -f "$p/share/hdtorque/$(basename "$f")" ] || err "EDS $(basename "$f") missing in share/hdtorque"
done
for f in operations.md troubleshooting.md; do
  [ -f "$p/share/doc/hdtorque/$f" ] || err "doc $f missing"
done
# Nothing of the build's tests or benchmarks is installed.
if find "$p" -name '*_test' -o -name 'test_*' | grep -q .; then err "test binaries were installed"; fi

# The unit as installed points at this prefix and verifies against the installed binary.
if [ -f "$unit" ]; then
  grep -q "^ExecStart=$p/sbin/hdtorqued --config $p/etc/hdtorque/hdtorqued.yaml\$" "$unit" ||
    err "installed unit's ExecStart not rewritten to the prefix: $(grep ^ExecStart= "$unit")"
  if [ -x "$p/sbin/hdtorqued" ]; then
    out=$(systemd-analyze verify --man=no "$unit" 2>&1) || err "installed unit does not verify: $out"
    [ -z "$out" ] || err "systemd-analyze verify on the installed unit: $out"
  fi
fi
if [ -x "$p/sbin/hdtorqued" ]; then
  out=$("$p/sbin/hdtorqued" --check-config "$p/etc/hdtorque/hdtorqued.yaml" 2>&1) ||
    err "installed configuration rejected by the installed daemon: $out"
fi
if [ -x "$p/bin/hdtorquectl" ]; then
  "$p/bin/hdtorquectl" --help >/dev/null || err "installed hdtorquectl --help failed"
fi

# ---- 2. prefix /usr under DESTDIR: the places a Debian system expects ----------------------------
d=$tmp/destdir
if ! DESTDIR=$d cmake --install "$build" --prefix /usr >"$tmp/install2.log" 2>&1; then
  cat "$tmp/install2.log" >&2
  err "DESTDIR install failed"
fi
for prog in $bin_progs; do [ -x "$d/usr/bin/$prog" ] || err "/usr/bin/$prog missing"; done
for prog in $sbin_progs; do [ -x "$d/usr/sbin/$prog" ] || err "/usr/sbin/$prog missing"; done
[ -f "$d/lib/systemd/system/hdtorqued.service" ] || err "/lib/systemd/system/hdtorqued.service missing"
grep -q '^ExecStart=/usr/sbin/hdtorqued --config /etc/hdtorque/hdtorqued.yaml$' "$d/lib/systemd/system/hdtorqued.service" 2>/dev/null ||
  err "unit for prefix /usr does not run /usr/sbin/hdtorqued"
[ -f "$d/etc/hdtorque/hdtorqued.yaml" ] || err "/etc/hdtorque/hdtorqued.yaml missing"
[ -f "$d/lib/systemd/network/80-can0.link" ] || err "/lib/systemd/network/80-can0.link missing"
[ -f "$d/usr/lib/sysusers.d/hdtorque.conf" ] || err "/usr/lib/sysusers.d/hdtorque.conf missing"
[ -d "$d/usr/share/hdtorque/examples" ] || err "/usr/share/hdtorque/examples missing"
[ -d "$d/usr/etc" ] && err "prefix /usr installed into /usr/etc"

[ $fail -eq 0 ] && echo "install layout checks passed ($(find "$p" -type f | wc -l) files below the prefix)"
exit $fail
