#!/usr/bin/env bash
# Reproduces the Bullet six-task results in docs/results.md (perception observations, the scripted
# operator in the loop) with the preset PRESET (default quick; PRESET=paper for the paper preset's
# sections, about an hour per six-task run here): CIDER, Finetune, Finetune + Replay, the
# single-task experts and DisCoRL (distilled from those experts) over SEEDS (default 1 2 3 4 5),
# EWC and the other offline baselines on seed 1, the ablations over ABLATION_SEEDS (default 1 2 3;
# ABLATION_SEEDS="" skips them), then summary tables and figures. Runs JOBS (default 2)
# single-threaded runs at a time; each run's log is next to its report. Re-running skips finished
# runs and resumes unfinished online ones; two instances (e.g. pinned to different CPUs) share the
# queue without running the same run twice.
# Usage: scripts/bullet_results.sh [build dir] [output dir]
set -euo pipefail
build=${1:-build}
out=${2:-runs/bullet}
jobs=${JOBS:-2}
preset=${PRESET:-quick}
bin="$(realpath "$build/examples/continual/cider_continual")"
mkdir -p "$out"
cd "$out"

run() {  # run <name> <driver arguments...>
  local name=$1
  shift
  if [ -f "$name/report.json" ]; then return; fi
  exec 9> "$name.lock"  # another instance of this script may be running the same queue
  flock -n 9 || { echo "$name: running in another instance, skipped"; return 0; }
  "$bin" run --suite bullet --preset "$preset" --out "$name" "$@" > "$name.log" 2>&1 || { echo "FAILED: $name (see $out/$name.log)"; return 1; }
  exec 9>&-
  echo "$name: $(grep 'final average' "$name.log")"
}
export -f run
export bin out preset

# The experts runs record the transitions DisCoRL and the offline methods learn from.
seeds=(${SEEDS:-1 2 3 4 5})
queue=()
for method in cider finetune replay experts; do
  for seed in "${seeds[@]}"; do queue+=("$method-s$seed --method $method --seed $seed"); done
done
queue+=("ewc-s1 --method ewc --seed 1")
# The ablations, each over the seeds in ABLATION_SEEDS (default 1 2 3), most informative first.
ablations=(
  "routing-both --routing both --label cider:routing=both"
  "routing-frozen --routing frozen --label cider:routing=frozen"
  "sampling-proportional --sampling proportional --label cider:sampling=proportional"
  "ratio-n0.5 --order 2,3 --ratio 2 --label cider:ratio=n0.5"
  "ratio-n1 --order 2,3 --ratio 1 --label cider:ratio=n1"
  "ratio-n2 --order 2,3 --ratio 0.5 --label cider:ratio=n2"
  "distill6-n1 --ratio 1 --label cider:ratio=n1,six-tasks"
  "distill6-n0.5 --ratio 2 --label cider:ratio=n0.5,six-tasks"
  "init-continue --order 0,1,2,3 --label cider:init=continue"
  "init-scratch --order 0,1,2,3 --scratch-stage 4 --label cider:init=scratch"
  "order-345612 --order 2,3,4,5,0,1 --label cider:order=345612"
  "order-142536 --order 0,3,1,4,2,5 --label cider:order=142536"
  "loss-reverse_kl --order 0,1 --loss reverse_kl --label cider:loss=reverse_kl"
  "loss-forward_kl --order 0,1 --loss forward_kl --label cider:loss=forward_kl"
  "loss-nll --order 0,1 --loss nll --label cider:loss=nll"
  "loss-mse --order 0,1 --loss mse --label cider:loss=mse"
)
for a in "${ablations[@]}"; do
  for seed in ${ABLATION_SEEDS-1 2 3}; do
    set -- $a
    queue+=("ablation-$1-s$seed --method cider --seed $seed ${a#* }")
  done
done
printf '%s\n' "${queue[@]}" | xargs -P "$jobs" -I{} bash -c 'run {}'
offline=()
for seed in "${seeds[@]}"; do offline+=("discorl-s$seed --method discorl --seed $seed --data experts-s$seed"); done
for method in bc td3bc sac_offline; do offline+=("$method-s1 --method $method --seed 1 --data experts-s1"); done
printf '%s\n' "${offline[@]}" | xargs -P "$jobs" -I{} bash -c 'run {}'

"$bin" summary cider-s*/ finetune-s*/ replay-s*/ ewc-s1 experts-s*/ bc-s1 td3bc-s1 sac_offline-s1 discorl-s*/ --out summary-methods
[ -n "${ABLATION_SEEDS-1 2 3}" ] || exit 0
"$bin" summary cider-s*/ ablation-routing-*/ ablation-sampling-*/ ablation-distill6-*/ --out summary-ablations
for group in order-345612 order-142536 init ratio loss; do "$bin" summary ablation-$group*/ --out summary-$group; done
