#!/usr/bin/env bash
# Installs what is missing (Debian 12 packages) and builds the release executable
# build/bin/blurmatch. Idempotent: a second run only rebuilds what changed.
#
#   scripts/bootstrap.sh            install + release build in build/
#   BUILD_DIR=... scripts/bootstrap.sh
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
if [[ ! -f "$BUILD_DIR/build.ninja" ]]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
echo "bootstrap: building $BUILD_DIR (release, $JOBS jobs)"
cmake --build "$BUILD_DIR" -j "$JOBS"
echo "bootstrap: built $BUILD_DIR/bin/blurmatch"
