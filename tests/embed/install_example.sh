#!/bin/sh
# Installs the build into a temporary prefix, builds examples/c against it with find_package(m2d)
# and with pkg-config, and runs both on a random small model and a corpus clip.
# Usage: install_example.sh BUILD_DIR SOURCE_DIR   (the clip: tests/data/corpus/edge_hires_96k.flac)
# CC, M2D_EXAMPLE_FLAGS and M2D_EXAMPLE_LIBS (set by ctest): the build's C compiler, and the flags
# and libraries a program linking its libm2d needs (the sanitizer build's -fsanitize=... and
# -lstdc++; empty otherwise).
set -eu
build=$1 src=$2
cc=${CC:-cc} flags=${M2D_EXAMPLE_FLAGS:-} libs=${M2D_EXAMPLE_LIBS:-}
tmp=$(mktemp -d /tmp/m2d_install.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" > "$tmp/install.log"
k=$(/usr/bin/python3 -c "import json,sys; print(len(json.load(open(sys.argv[1]))['phrases']))" "$src/models/demo_library/library.json")
/usr/bin/python3 "$src/tools/convert.py" --random 3 --config small --k "$k" --model-id example "$tmp/model.m2dw" > /dev/null
cmake -S "$src/examples/c" -B "$tmp/by-cmake" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_C_COMPILER="$cc" -DCMAKE_C_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags $libs" > "$tmp/cfg.log"
cmake --build "$tmp/by-cmake" > "$tmp/build.log"
export PKG_CONFIG_PATH="$tmp/prefix/lib/pkgconfig"
# shellcheck disable=SC2086  # $flags is a list of options
"$cc" $flags "$src/examples/c/example.c" $(pkg-config --cflags --libs m2d) -Wl,-rpath,"$tmp/prefix/lib" $libs -o "$tmp/by-pkgconfig"
song="$src/tests/data/corpus/edge_hires_96k.flac"
LD_LIBRARY_PATH="$tmp/prefix/lib" "$tmp/by-cmake/m2d_c_example" "$tmp/model.m2dw" "$src/models/demo_library" "$song" "$tmp/a.json"
"$tmp/by-pkgconfig" "$tmp/model.m2dw" "$src/models/demo_library" "$song" "$tmp/b.json"
cmp "$tmp/a.json" "$tmp/b.json"
/usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1])); assert d['format']=='m2d-choreography' and d['phrases']" "$tmp/a.json"
echo "installed example: find_package and pkg-config builds agree"
