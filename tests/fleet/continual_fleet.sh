#!/usr/bin/env bash
# The continual driver with --actors 2 on two PointReach tasks: each stage's episodes come from two
# actor processes over loopback. One actor is killed with SIGKILL mid-stage: the learner goes on,
# restarts it, and the run finishes both stages with every actor exiting 0 at each stage's end,
# nothing rejected, a report, and distillation in stage 2; the progress lines carry each actor's
# env steps per second and parameter versions.
# Usage: continual_fleet.sh DRIVER WORK
set -euo pipefail
driver=$1 work=$2
rm -rf "$work"
mkdir -p "$work"
echo '{"trainer": {"stop_on_success": false}}' > "$work/nostop.json"
"$driver" run --suite point_reach --tasks 2 --preset quick --steps 4000 --seed 3 --actors 2 --config "$work/nostop.json" \
    --out "$work/run" >"$work/stdout.log" 2>"$work/stderr.log" &
learner=$!
victim=""
for _ in $(seq 1 300); do  # an actor of stage 1, once the learner has stored some of its episodes (at most 30 s)
  victim=$(pgrep -P "$learner" -f -- "--actor-id 1 --actor-stage 0" || true)
  if [ -n "$victim" ] && grep -q "train step" "$work/stderr.log"; then break; fi
  sleep 0.1
done
[ -n "$victim" ] || { echo "no actor of stage 1 found"; cat "$work/stderr.log"; exit 1; }
kill -9 "$victim"
echo "killed actor 1 of stage 1 (pid $victim)"
wait "$learner" || { echo "the run failed:"; cat "$work/stderr.log"; exit 1; }
cat "$work/stderr.log" | grep -v " step " || true
grep -q "fleet: actor 1 ended mid-stage .*: restarted" "$work/stderr.log" || { echo "the killed actor was not restarted"; exit 1; }
[ "$(grep -c "fleet: .* from 2 actors, .* 0 rejected, .* actor exits 0,0" "$work/stderr.log")" -eq 2 ] ||
  { echo "expected two stages served by 2 actors that exit 0, nothing rejected"; exit 1; }
grep -q "fleet: .* 1 restarts, actor exits 0,0" "$work/stderr.log" || { echo "stage 1 should count one restart"; exit 1; }
python3 - "$work/run/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["completed_stages"] == 2, r["completed_stages"]
assert r["config"]["fleet_actors"] == 2, r["config"].get("fleet_actors")
for s in r["stages"]:
    assert s["env_steps"] >= 4000, s["env_steps"]
print("final average", r["final_average"])
PY
grep -q "stage 2 (reach1): .* [1-9][0-9]* distillation updates" "$work/stderr.log" || { echo "no distillation in stage 2"; exit 1; }
for a in 0 1; do
  grep -qE "\[reach1\] train step .* actor${a}_env_steps_per_s [1-9][0-9.e+]* actor${a}_version [1-9]" "$work/stderr.log" ||
    { echo "no progress line of stage 2 with actor $a's env steps per second and version"; exit 1; }
done
versions=$(grep -oE "\[reach1\] train step .* param_version [0-9]+" "$work/stderr.log" | grep -oE "[0-9]+$")
[ "$(echo "$versions" | sort -n | tail -1)" -gt "$(echo "$versions" | head -1)" ] ||
  { echo "param_version does not grow over stage 2's progress lines: $versions"; exit 1; }
echo "continual run over the fleet: both stages done, the killed actor restarted"
