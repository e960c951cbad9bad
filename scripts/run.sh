#!/usr/bin/env bash
# Set-up (packages, Release build) and the main job with its default configuration: CIDER over the
# six Bullet tasks in the paper's order (perception observations, the scripted operator in the
# loop, the quick preset), which prints the success matrix and writes the report and pictures to
# runs/main/. Extra arguments go to the driver (e.g. --seed 2, or --preset paper).
set -euo pipefail
cd "$(dirname "$0")/.."
CIDER_TARGETS=cider_continual bash scripts/setup.sh
# A re-run with the same arguments resumes after the last finished task (the driver's resume); with
# other arguments it starts over, so that one run directory never mixes two configurations.
args="$*"
if [ -d runs/main ] && [ "$(cat runs/main/arguments 2>/dev/null)" != "$args" ]; then
  echo "runs/main was started with other arguments: starting over" >&2
  rm -rf runs/main
fi
mkdir -p runs/main
printf '%s' "$args" >runs/main/arguments
./build/examples/continual/cider_continual run --method cider --suite bullet --preset quick --seed 1 --out runs/main "$@"
