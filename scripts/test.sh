#!/usr/bin/env bash
# Installs the dependencies (Debian 12 packages), builds everything (Release, Ninja, into build/) and runs the
# whole test suite through ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
ctest --test-dir build --output-on-failure -j2
