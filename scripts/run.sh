#!/usr/bin/env bash
# Set-up (packages, Release build) and the main job with its default configuration: CIDER over the
# six Bullet tasks in the paper's order (perception observations, the scripted operator in the
# loop, the quick preset), which prints the success matrix and writes the report and pictures to
# runs/main/. Extra arguments go to the driver (e.g. --seed 2, or --preset paper).
set -euo pipefail
cd "$(dirname "$0")/.."
CIDER_TARGETS=cider_continual bash scripts/setup.sh
rm -rf runs/main
./build/examples/continual/cider_continual run --method cider --suite bullet --preset quick --seed 1 --out runs/main "$@"
