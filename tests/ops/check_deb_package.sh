#!/bin/bash
# Builds the Debian package with CPack from an already built tree and checks what is inside.
# usage: check_deb_package.sh BUILD_DIR
set -u
build=$1
fail=0
err() { echo "FAIL: $*" >&2; fail=1; }
command -v dpkg-deb >/dev/null || { echo "dpkg-deb is not installed" >&2; exit 1; }
tmp=$(mktemp -d /tmp/hdt-deb-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
if ! cpack --config "$build/CPackConfig.cmake" -G DEB -B "$tmp" >"$tmp/cpack.log" 2>&1; then
  cat "$tmp/cpack.log" >&2
  exit 1
fi
deb=$(ls "$tmp"/*.deb 2>/dev/null | head -1)
[ -n "$deb" ] || { cat "$tmp/cpack.log" >&2; echo "no .deb produced" >&2; exit 1; }
echo "package: $(basename "$deb") ($(stat -c %s "$deb") bytes)"
info=$(dpkg-deb -I "$deb")
contents=$(dpkg-deb -c "$deb")
grep -q '^ Package: hdtorque$' <<<"$info" || err "Package is not hdtorque"
grep -q '^ Depends:.*libc6' <<<"$info" || err "no shared-library dependencies computed: $(grep Depends <<<"$info")"
grep -q '^ Depends:.*systemd' <<<"$info" || err "does not depend on systemd"
for f in ./usr/bin/hdtorquectl ./lib/systemd/system/hdtorqued.service ./lib/systemd/system/hdtorqued@.service \
         ./etc/hdtorque/hdtorqued.yaml \
         ./usr/lib/sysusers.d/hdtorque.conf ./usr/share/hdtorque/examples/systemd-networkd/80-can0.network \
         ./usr/share/doc/hdtorque/operations.md ./lib/systemd/network/80-can0.link \
         ./usr/share/hdtorque/plot_bode.py; do
  grep -q " $f\$" <<<"$contents" || err "$f not in the package"
done
for f in $2; do grep -q " ./usr/sbin/$f\$" <<<"$contents" || err "/usr/sbin/$f not in the package"; done
grep -q ' ./usr/etc' <<<"$contents" && err "package installs into /usr/etc"
mkdir "$tmp/ctl"
dpkg-deb -e "$deb" "$tmp/ctl"
grep -qx '/etc/hdtorque/hdtorqued.yaml' "$tmp/ctl/conffiles" 2>/dev/null || err "configuration is not a conffile"
for s in postinst prerm postrm; do [ -x "$tmp/ctl/$s" ] || err "maintainer script $s missing"; done
grep -q 'systemd-sysusers hdtorque.conf' "$tmp/ctl/postinst" || err "postinst does not create the user"
grep -q 'systemctl enable' "$tmp/ctl/postinst" | grep -v '^#' | grep -q . && err "postinst enables the service"
sh -n "$tmp/ctl/postinst" && sh -n "$tmp/ctl/prerm" && sh -n "$tmp/ctl/postrm" || err "maintainer script syntax"
[ $fail -eq 0 ] && echo "package checks passed"
exit $fail
