#!/usr/bin/env bash
# Installs (with apt) everything m2d's build, tests and demo need. Idempotent and quiet: when
# every package is already there it only runs dpkg-query and returns in well under a second.
set -euo pipefail

PACKAGES=(
  cmake make g++ clang pkg-config ccache     # build (clang: libFuzzer targets; ccache: cached rebuilds)
  libomp-dev                                  # OpenMP runtime for clang builds
  libeigen3-dev libfftw3-dev libsndfile1-dev libsoxr-dev
  libxxhash-dev nlohmann-json3-dev libcli11-dev doctest-dev libcpp-httplib-dev libssl-dev
  python3-requests nodejs                    # tests/server: the documented Python requests and JavaScript fetch clients
  zlib1g-dev                                  # dance/bvh_read: gzip BVH takes; tests/audio: the corpus .npz fixtures
  python3-torch python3-numpy python3-scipy  # the PyTorch oracle and tools/ (use /usr/bin/python3)
  libopenblas0-pthread                       # torch links the reference BLAS without it: bench/train_step.py baseline
  python3-mir-eval python3-soundfile          # bench/phrase_metrics.py (melody and segment metrics, decoding for the Essentia baseline)
  python3-jsonschema chromium                # dance tests: choreography schema, the HTML viewer in headless Chromium
  blender assimp-utils nodejs                # motion outputs in real clients (tests/dance/clients; npm: its setup.sh)
  pybind11-dev python3-pybind11 python3-dev  # the Python module (python/)
  libdnnl-dev                                # optional -DM2D_WITH_ONEDNN=ON build (backends/onednn) and its tests
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
