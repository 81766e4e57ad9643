#!/usr/bin/env bash
# Installs exactly the Debian bookworm packages shapeprobe needs. Idempotent; runs as root or via sudo.
set -euo pipefail
PKGS=(
  build-essential cmake ninja-build pkg-config
  libcgal-dev libeigen3-dev libgmp-dev libmpfr-dev libboost-dev
  libyaml-cpp-dev libmuparser-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev
  libmujoco-dev libmujoco-samples libqhull-dev libgl-dev libopengl-dev libegl-dev libglfw3-dev libosmesa6-dev
  xvfb
)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PKGS[@]} packages present"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install_deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
