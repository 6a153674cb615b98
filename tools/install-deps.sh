#!/usr/bin/env bash
# install-deps.sh — make sure the Debian 12 packages hdtorque needs are installed.
#
#   tools/install-deps.sh            install what is missing (as root), or explain how (not root)
#   tools/install-deps.sh --check    only report; exit 1 when something is missing
#   tools/install-deps.sh --list     print the package list, one per line
#
# This file is the one place where the project's packages are listed. It runs `apt-get update`
# at most once, and only when something is missing. Nothing is ever downloaded from elsewhere.
set -euo pipefail

PACKAGES=(
  # build
  build-essential cmake ninja-build pkg-config
  # libraries
  libeigen3-dev libspdlog-dev libyaml-cpp-dev libsystemd-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  # SocketCAN without kernel CAN: user-mode Linux, module loading, ip/tc, candump/cansend
  user-mode-linux kmod iproute2 can-utils
  # CANopen test peers, plots, scenario files
  python3 python3-can python3-numpy python3-matplotlib python3-yaml
  # service (systemd-analyze verify for the unit files; the real-systemd restart test runs systemd
  # itself, and finds its main process with pgrep: procps, not in a minimal Debian image)
  systemd procps
  file  # cpack -G DEB: dpkg-shlibdeps needs it (tests/ops)
  # latency comparison beside hdtorque-latency (cyclictest)
  rt-tests
  # naming check (tools/lint.sh) and the layout of docs/style.md
  clang-tidy clang-format
  # fuzzers (libFuzzer)
  clang libclang-rt-14-dev
  # RealtimeSanitizer (tools/rtsan.sh; clang >= 20: Debian 12 has clang 22 in bookworm-security)
  clang-22 libclang-rt-22-dev
)

mode=install
case "${1:-}" in
  "") ;;
  --check) mode=check ;;
  --list) printf '%s\n' "${PACKAGES[@]}"; exit 0 ;;
  -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "install-deps: unknown option '$1' (try --help)" >&2; exit 2 ;;
esac

if ! command -v dpkg-query >/dev/null 2>&1; then
  echo "install-deps: dpkg-query not found: this script expects Debian 12 (bookworm)" >&2
  exit 1
fi

missing=()
for p in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Abbrev}' "$p" 2>/dev/null || true)
  [[ $status == ii* ]] || missing+=("$p")
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#PACKAGES[@]} Debian packages present"
  exit 0
fi

apt_line="DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ${missing[*]}"
if [[ $mode == check ]]; then
  echo "install-deps: missing: ${missing[*]}" >&2
  exit 1
fi
if [[ $(id -u) -ne 0 ]]; then
  echo "install-deps: missing Debian packages: ${missing[*]}" >&2
  echo "install-deps: run as root (or re-run this script as root):" >&2
  echo "  sudo apt-get update && sudo $apt_line" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update
apt-get install -y --no-install-recommends "${missing[@]}"

still=()
for p in "${missing[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Abbrev}' "$p" 2>/dev/null || true)
  [[ $status == ii* ]] || still+=("$p")
done
if [[ ${#still[@]} -gt 0 ]]; then
  echo "install-deps: still missing after apt-get install: ${still[*]}" >&2
  exit 1
fi
echo "install-deps: done"
