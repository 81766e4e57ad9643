#!/usr/bin/env bash
# Installs the dependencies (Debian 12 packages), builds shapeprobe (Release, Ninja, into build/) and runs the
# default scenario headless. Prints where the outputs went. Exits with the run's exit code (README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build --target shapeprobe
status=0
build/apps/shapeprobe run scenarios/default.yaml || status=$?
echo
echo "run_default: outputs in $(pwd)/runs/default (mesh.ply, mesh.off, samples.xyz, metrics.json, trajectory.jsonl)"
exit "$status"
