#!/usr/bin/env bash
# Installs the Debian packages drtr needs that are missing (run as root on Debian 12).
#   scripts/install-deps.sh            build, test and benchmark dependencies
#   scripts/install-deps.sh --fuzz     also clang and its runtime, for the libFuzzer targets
set -euo pipefail

packages=(cmake g++ ninja-build pkg-config libeigen3-dev libpng-dev nlohmann-json3-dev
          libgtest-dev libbenchmark-dev libcli11-dev libcairo2-dev)
if [[ "${1:-}" == "--fuzz" ]]; then
  packages+=(clang libclang-rt-14-dev)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]} == 0)); then
  exit 0
fi

echo "drtr: installing missing Debian packages: ${missing[*]}" >&2
if [[ $(id -u) -ne 0 ]]; then
  sudo=sudo
else
  sudo=
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
