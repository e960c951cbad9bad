#!/usr/bin/env bash
# The learner of `cider_fleet run` killed with SIGKILL mid-run, then run again with the same --out:
# its actors go with it (they are its children), the new learner resumes from its last save, the
# new actors resend nothing twice, and the run finishes its budget with every actor exiting 0.
# Usage: fleet_learner_kill.sh DRIVER WORK
set -euo pipefail
driver=$1 work=$2
args=(run --suite point_reach --task 0 --actors 2 --preset quick --steps 1500 --save-every 200 --eval-episodes 5
      --demonstrations 3 --endpoint "tcp://127.0.0.1:*" --out "$work/run")
rm -rf "$work"
mkdir -p "$work"
"$driver" "${args[@]}" >"$work/first.log" 2>&1 &
learner=$!
for _ in $(seq 1 600); do  # the first saves (at most 60 s)
  if [ -f "$work/run/learner/manifest.json" ] && grep -q '"env_steps": [4-9][0-9][0-9]' "$work/run/learner/manifest.json"; then break; fi
  sleep 0.1
done
grep -q '"env_steps"' "$work/run/learner/manifest.json" || { echo "no save within 60 s"; cat "$work/first.log"; exit 1; }
actors=$(pgrep -P "$learner" | tr '\n' ' ')
kill -9 "$learner"
wait "$learner" 2>/dev/null || true
for _ in $(seq 1 50); do  # the actors follow their learner (PR_SET_PDEATHSIG)
  alive=0
  for a in $actors; do kill -0 "$a" 2>/dev/null && alive=1; done
  [ $alive -eq 0 ] && break
  sleep 0.1
done
[ $alive -eq 0 ] || { echo "actors $actors outlived their learner"; exit 1; }
saved=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['meta']['fleet']['env_steps'])" "$work/run/learner/manifest.json")
echo "killed the learner after a save at $saved env steps"

"$driver" "${args[@]}" >"$work/second.log" 2>&1 || { echo "the resumed run failed:"; cat "$work/second.log"; exit 1; }
grep -q "resumed .* at $saved env steps" "$work/second.log" || { echo "the second run did not resume at $saved:"; cat "$work/second.log"; exit 1; }
python3 - "$work/run/fleet_report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
assert r["env_steps"] >= 1500, r["env_steps"]
assert r["actor_exit_codes"] == [0, 0], r["actor_exit_codes"]
t = r["transport"]
assert t["rejected"] == 0, t
print("resumed run: %d env steps, %d learner steps, %d episodes dropped" % (r["env_steps"], r["learner_steps"], t["dropped_episodes"]))
PY
