#!/bin/sh
# Installs the build into a temporary prefix, builds examples/c against it with find_package(m2d)
# and with pkg-config, and runs both on a random small model and a corpus clip.
# Usage: install_example.sh BUILD_DIR SOURCE_DIR SHARED_DIR
set -eu
build=$1 src=$2 shared=$3
tmp=$(mktemp -d /tmp/m2d_install.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" > "$tmp/install.log"
k=$(/usr/bin/python3 -c "import json,sys; print(len(json.load(open(sys.argv[1]))['phrases']))" "$src/models/demo_library/library.json")
/usr/bin/python3 "$src/tools/convert.py" --random 3 --config small --k "$k" --model-id example "$tmp/model.m2dw" > /dev/null
cmake -S "$src/examples/c" -B "$tmp/by-cmake" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release > "$tmp/cfg.log"
cmake --build "$tmp/by-cmake" > "$tmp/build.log"
export PKG_CONFIG_PATH="$tmp/prefix/lib/pkgconfig"
cc "$src/examples/c/example.c" $(pkg-config --cflags --libs m2d) -Wl,-rpath,"$tmp/prefix/lib" -o "$tmp/by-pkgconfig"
song="$shared/corpus/edge_hires_96k.flac"
LD_LIBRARY_PATH="$tmp/prefix/lib" "$tmp/by-cmake/m2d_c_example" "$tmp/model.m2dw" "$src/models/demo_library" "$song" "$tmp/a.json"
"$tmp/by-pkgconfig" "$tmp/model.m2dw" "$src/models/demo_library" "$song" "$tmp/b.json"
cmp "$tmp/a.json" "$tmp/b.json"
/usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1])); assert d['format']=='m2d-choreography' and d['phrases']" "$tmp/a.json"
echo "installed example: find_package and pkg-config builds agree"
