#!/usr/bin/env bash
# Installs the Khronos glTF validator (npm gltf-validator, pinned in package.json) into
# tests/dance/clients/node_modules (git-ignored) for the dance_gltf_validator test. Idempotent:
# returns at once when it is there. Installs Debian's npm first when there is none.
set -euo pipefail
cd "$(dirname "$0")"
[ -f node_modules/gltf-validator/package.json ] && exit 0
if ! command -v npm >/dev/null; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm
fi
npm install --no-audit --no-fund --no-package-lock --silent
