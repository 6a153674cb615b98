#!/bin/bash
# Every program's --help and --version: exit 0, an EXAMPLES section in the help, and a version line
# "PROGRAM VERSION (git REVISION)" with CMake's project version; the subcommand helps a newcomer
# tries first (hdtorquectl identify --help, design --help) exit 0 too.
# usage: check_help_version.sh BIN_DIR VERSION PROGRAM...
set -u
bin=$1
version=$2
shift 2
fail=0
err() { echo "FAIL: $*" >&2; fail=1; }
for prog in "$@"; do
  exe=$bin/$prog
  [ -x "$exe" ] || { err "$exe missing"; continue; }
  help=$("$exe" --help 2>&1); rc=$?
  [ $rc -eq 0 ] || err "$prog --help exited $rc: $(echo "$help" | head -n 3)"
  echo "$help" | grep -q '^EXAMPLES$' || err "$prog --help has no EXAMPLES section"
  v=$("$exe" --version 2>&1); rc=$?
  [ $rc -eq 0 ] || err "$prog --version exited $rc: $v"
  echo "$v" | grep -Eqx "$prog $version \(git ([0-9a-f]{7,40}(-dirty)?|unknown)\)" ||
    err "$prog --version printed '$v', expected '$prog $version (git REVISION)'"
done
if [ -x "$bin/hdtorquectl" ]; then
  for sub in identify design afc reference gain "fault reset" status; do
    # shellcheck disable=SC2086
    out=$("$bin/hdtorquectl" $sub --help 2>&1) || err "hdtorquectl $sub --help failed: $(echo "$out" | head -n 2)"
  done
  "$bin/hdtorquectl" --help | grep -q 'AXIS is an axis' || err "hdtorquectl --help does not explain AXIS"
fi
# The Python example (standard library + matplotlib, imported only when it runs).
py=${HDT_SOURCE_DIR:-}/clients/python/examples/live_plot.py
if [ -n "${HDT_SOURCE_DIR:-}" ]; then
  help=$(/usr/bin/python3 "$py" --help 2>&1) || err "live_plot.py --help failed: $(echo "$help" | head -n 2)"
  echo "$help" | grep -q '^EXAMPLES$' || err "live_plot.py --help has no EXAMPLES section"
  v=$(/usr/bin/python3 "$py" --version 2>&1)
  echo "$v" | grep -Eqx "live_plot.py $version \(exchange layout [0-9]+\)" ||
    err "live_plot.py --version printed '$v', expected 'live_plot.py $version (exchange layout N)'"
fi
[ $fail -eq 0 ] && echo "--help and --version of $# programs checked"
exit $fail
