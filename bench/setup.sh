#!/usr/bin/env bash
# Installs what bench/compare.py's peers need (not needed to build or test m2d):
# OpenBLAS for Debian's PyTorch (the alternatives then route torch's BLAS to it), python3-onnx
# for the export, and ONNX Runtime for Node into bench/ort/node_modules (git-ignored). The
# package's postinstall step tries to fetch GPU files from outside; the CPU binaries ship inside
# the npm package, so the step is skipped.
set -euo pipefail
cd "$(dirname "$0")"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
need=()
for p in libopenblas0-pthread python3-onnx; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
command -v npm >/dev/null || need+=(nodejs npm)
if [ ${#need[@]} -gt 0 ]; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
[ -d ort/node_modules/onnxruntime-node ] || (cd ort && ONNXRUNTIME_NODE_INSTALL=skip npm install --no-audit --no-fund)
