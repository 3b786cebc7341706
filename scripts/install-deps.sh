#!/usr/bin/env bash
# Installs blurmatch's build, test and run-time dependencies from Debian 12's packages.
# Idempotent and non-interactive: when everything is already installed it only checks
# (a second or two) and touches nothing.
#
#   scripts/install-deps.sh            everything (build, tests, benchmarks)
#   scripts/install-deps.sh --check    list what is missing and exit 1 if anything is
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config ninja-build iproute2
  # acquisition: GenICam / GigE Vision, GPIO
  libaravis-dev aravis-tools aravis-tools-cli libusb-1.0-0-dev
  libgpiod-dev gpiod
  # estimation
  libopencv-dev libceres-dev libeigen3-dev
  # render
  libglfw3-dev libepoxy-dev libgl1-mesa-dri xvfb xauth
  # config, command line, I/O
  libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libpng-dev libcairo2-dev
  # tests and benchmarks
  googletest libgtest-dev libgmock-dev libbenchmark-dev libapriltag-dev
  # fuzzing (scripts/fuzz.sh): clang with libFuzzer
  clang libclang-rt-14-dev
  chromium
  # blurmatch batch --engine slurm and its tests: a one-node cluster (scripts/slurm-local.sh)
  slurm-wlm munge
)

missing=()
for p in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Abbrev}' "$p" 2>/dev/null || true)
  [[ "$status" == ii* ]] || missing+=("$p")
done

if [[ "${1:-}" == "--check" ]]; then
  if ((${#missing[@]})); then echo "missing: ${missing[*]}"; exit 1; fi
  echo "all ${#PACKAGES[@]} packages installed"; exit 0
fi

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} package(s): ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
