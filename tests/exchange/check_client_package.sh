#!/bin/bash
# The installed client ABI as a robot's controller sees it. Installs the component "client" of
# BUILD_DIR (headers, CMake package, pkg-config file; nothing needs to be built) into a temporary
# prefix, then, from copies of clients/cpp/examples in a temporary directory, so that nothing can
# reach the source tree's headers:
#   1. every installed header compiles on its own with only the prefix's include directory
#      (C++17, -Wall -Wextra -Wpedantic -Werror: no header depends on one that is not installed);
#   2. the examples' own CMake project configures with find_package(hdtorque CONFIG REQUIRED)
#      against that prefix (and finds it there), builds, and its compile lines name no directory of
#      the source tree; the programs run (--help, --version);
#   3. the impedance example builds with `pkg-config --cflags --libs hdtorque-client` of that prefix.
# usage: check_client_package.sh SOURCE_DIR BUILD_DIR CMAKE CXX_COMPILER GENERATOR MAKE_PROGRAM PKG_CONFIG
set -u
src=$1 build=$2 cmake=$3 cxx=$4 gen=$5 make=$6 pkgconfig=$7
fail=0
err() { echo "FAIL: $*" >&2; fail=1; }
tmp=$(mktemp -d /tmp/hdt-client-package-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
p=$tmp/prefix
if ! "$cmake" --install "$build" --prefix "$p" --component client >"$tmp/install.log" 2>&1; then
  cat "$tmp/install.log" >&2
  echo "FAIL: cmake --install --component client failed" >&2
  exit 1
fi
echo "installed below the prefix:"
(cd "$p" && find . -type f | sed 's|^\./|  |' | LC_ALL=C sort)
for f in include/hdtorque/exchange.h include/hdtorque/client.h share/cmake/hdtorque/hdtorqueConfig.cmake \
         share/cmake/hdtorque/hdtorqueConfigVersion.cmake share/cmake/hdtorque/hdtorqueTargets.cmake \
         share/pkgconfig/hdtorque-client.pc; do
  [ -f "$p/$f" ] || err "$f not installed"
done
mkdir -p "$tmp/examples"
cp "$src"/clients/cpp/examples/CMakeLists.txt "$src"/clients/cpp/examples/*.cpp "$tmp/examples/"
cd "$tmp" || exit 1
flags=(-std=c++17 -Wall -Wextra -Wpedantic -Werror)

# ---- 1. each installed header on its own --------------------------------------------------------
for h in "$p"/include/hdtorque/*.h; do
  rel=${h#"$p"/include/}
  printf '#include <%s>\nint main() { return 0; }\n' "$rel" >"$tmp/alone.cpp"
  "$cxx" "${flags[@]}" -fsyntax-only -I"$p/include" "$tmp/alone.cpp" 2>"$tmp/alone.log" ||
    { cat "$tmp/alone.log" >&2; err "installed $rel does not compile on its own"; }
done

# ---- 2. find_package(hdtorque CONFIG REQUIRED) -----------------------------------------------------
b=$tmp/build-cmake
if "$cmake" -S "$tmp/examples" -B "$b" -G "$gen" -DCMAKE_MAKE_PROGRAM="$make" -DCMAKE_CXX_COMPILER="$cxx" \
     -DCMAKE_PREFIX_PATH="$p" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF -DCMAKE_EXPORT_COMPILE_COMMANDS=ON \
     -DCMAKE_CXX_FLAGS="-Wall -Wextra -Wpedantic -Werror" >"$tmp/configure.log" 2>&1; then
  dir=$(sed -n 's/^hdtorque_DIR:PATH=//p' "$b/CMakeCache.txt")
  [ "$dir" = "$p/share/cmake/hdtorque" ] || err "find_package found hdtorque in '$dir', not in the prefix"
  if "$cmake" --build "$b" >"$tmp/build.log" 2>&1; then
    grep -qF -- "$p/include" "$b/compile_commands.json" || err "the compile lines do not name the prefix's include directory"
    grep -qF -- "$src" "$b/compile_commands.json" && err "the compile lines name the source tree: $(grep -o -- "[^ \"]*${src}[^ \"]*" "$b/compile_commands.json" | head -n 3)"
    for ex in hdtorque-impedance-example hdtorque-arm-client; do
      "$b/$ex" --help >/dev/null || err "$ex --help (find_package build) failed"
      "$b/$ex" --version | grep -q "^$ex " || err "$ex --version (find_package build) does not name the program"
    done
  else
    cat "$tmp/build.log" >&2
    err "the examples do not build with find_package(hdtorque)"
  fi
else
  cat "$tmp/configure.log" >&2
  err "the examples' project does not configure with find_package(hdtorque CONFIG REQUIRED)"
fi

# ---- 3. pkg-config ------------------------------------------------------------------------------
export PKG_CONFIG_LIBDIR=$p/share/pkgconfig PKG_CONFIG_PATH=
if cflags=$("$pkgconfig" --cflags hdtorque-client) && libs=$("$pkgconfig" --libs hdtorque-client); then
  read -r -a cf <<<"$cflags"
  read -r -a lf <<<"$libs"
  [ "${cf[*]}" = "-I$p/include" ] || err "pkg-config --cflags hdtorque-client: '$cflags', not -I$p/include"
  if "$cxx" "${flags[@]}" "${cf[@]}" -o "$tmp/impedance_client" "$tmp/examples/impedance_client.cpp" "${lf[@]}" \
       2>"$tmp/pc.log"; then
    "$tmp/impedance_client" --help >/dev/null || err "impedance_client --help (pkg-config build) failed"
  else
    cat "$tmp/pc.log" >&2
    err "impedance_client does not build with pkg-config's flags"
  fi
else
  err "pkg-config does not know hdtorque-client in $p/share/pkgconfig"
fi

[ $fail -eq 0 ] && echo "client package checks passed: find_package and pkg-config builds of the examples"
exit $fail
