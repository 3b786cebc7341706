#!/usr/bin/env bash
# The main job, on the embedded default (the simulated rig), from a fresh clone:
# installs what is missing, builds, and runs `blurmatch demo` into demo-out/.
#
#   scripts/demo.sh [DEMO OPTIONS]      e.g. scripts/demo.sh --out /tmp/demo
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/bootstrap.sh
exec build/bin/blurmatch demo "$@"
