#!/usr/bin/env bash
# The single-task table of docs/journal/2026-12-17-1d53c84-single-task-bc.md: single-task RLPD
# from scratch on each Bullet task (`--method experts`, quick preset, perception observations, the
# scripted operator in the loop), 30k env steps, no early stop and no hand-over of the best
# evaluation, so each run shows whether a policy that has learned its task keeps it. Runs JOBS
# (default 2) runs at a time and prints the table (scripts/tables/single_task_table.py).
# Usage: scripts/single_task_results.sh [build dir] [output dir]
# The rows made with a patched scratch build (observation variants, the orientation clamp, the
# torque limit) are not rerun here: their patches are in docs/data/single-task/patches/.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build=${1:-build}
out=${2:-runs/single-task}
bin="$(realpath "$build/examples/continual/cider_continual")"
mkdir -p "$out"
cd "$out"
no_stop='"trainer": {"stop_on_success": false, "restore_best": false}'
echo "{$no_stop, \"rlpd\": {\"bc_weight\": 0}}" > base.json                     # the paper's RLPD
echo "{$no_stop, \"rlpd\": {\"bc_weight\": 0, \"gamma\": 0.99}}" > g99.json
echo "{$no_stop, \"rlpd\": {\"bc_weight\": 0.1}}" > bc01.json
echo "{$no_stop}" > bc1.json                                                    # the suite's default, 1.0
jobs=()
for s in 1 2 3; do
  for v in base g99 bc01 bc1; do jobs+=("$v-s$s --seed $s --config $v.json"); done
  jobs+=("tray-expbc-s$s --seed $s --order 5 --config bc1.json")                 # the chip tray alone
done
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -I{} bash -c 'set -- {}; [ -f "$1/report.json" ] || "'"$bin"'" run --method experts --suite bullet --preset quick --out "$1" ${*:2} > "$1.log" 2>&1'
python3 "$here/tables/single_task_table.py" .
