#!/usr/bin/env bash
# Kill -9 at any moment: runs the continual driver once without interruption, then again in a
# fresh directory, killing it with SIGKILL over and over and re-running the same command (which
# resumes after the last completed stage) until it finishes; and again, until enough kills. Half of the kills come from outside
# at a random moment (mostly during a stage's training); the other half from inside, at a random
# step of a file write (CIDER_TEST_CRASH_AT_WRITE_STEP, see detail/fs.hpp: mid-file, before an
# fsync, before a rename; in the learner checkpoint, an archive, the teacher cache, the report).
# After every kill each file in the run directory must be whole (cider_run_check validate); at
# the end the report and every checkpoint must be bit-identical to the uninterrupted run's
# (cider_run_check compare, wall-clock times aside).
# Usage: kill_resume.sh DRIVER CHECKER WORK [kills, default 24] [random seed, default 1]
set -euo pipefail
driver=$1 checker=$2 work=$3
kills_wanted=${4:-24}
RANDOM=${5:-1}
args=(run --method cider --suite point_reach --tasks 3 --preset quick --steps 300 --seed 3)

rm -rf "$work"
mkdir -p "$work"
start=$(date +%s%N)
"$driver" "${args[@]}" --out "$work/reference" >"$work/reference.log" 2>&1 || { cat "$work/reference.log"; exit 1; }
reference_ms=$(( ($(date +%s%N) - start) / 1000000 ))
echo "uninterrupted run: ${reference_ms} ms"

# One round: a fresh directory, killed and resumed until the run finishes, then compared with
# the reference. Rounds repeat until enough kills have been made.
kills=0 inside=0 outside=0 rounds=0 attempt=0
while :; do
  rounds=$((rounds + 1))
  rm -rf "$work/killed"
  finished=0
  for _ in $(seq 1 60); do
    attempt=$((attempt + 1))
    log="$work/attempt-$attempt.log"
    status=0
    if [ $kills -ge "$kills_wanted" ]; then
      "$driver" "${args[@]}" --out "$work/killed" >"$log" 2>&1 || status=$?
    elif [ $((attempt % 2)) -eq 0 ]; then
      # From inside: the N-th write step of this process (a stage has about 450: teacher cache,
      # archive, learner checkpoint; the report a few more).
      step=$(( RANDOM % 500 + 1 ))
      CIDER_TEST_CRASH_AT_WRITE_STEP=$step "$driver" "${args[@]}" --out "$work/killed" >"$log" 2>&1 || status=$?
      [ $status -eq 137 ] && inside=$((inside + 1))
    else
      # From outside, at a random moment within an uninterrupted run's duration.
      delay_ms=$(( (RANDOM * 32768 + RANDOM) % (reference_ms + 1) ))
      "$driver" "${args[@]}" --out "$work/killed" >"$log" 2>&1 &
      pid=$!
      sleep "$(printf '%d.%03d' $((delay_ms / 1000)) $((delay_ms % 1000)))"
      kill -KILL "$pid" 2>/dev/null || true
      wait "$pid" 2>/dev/null || status=$?
      [ $status -eq 137 ] && outside=$((outside + 1))
    fi
    if [ $status -eq 137 ]; then
      kills=$((kills + 1))
      "$checker" validate "$work/killed" >"$work/validate-$attempt.log" 2>&1 || {
        echo "after kill $kills (attempt $attempt, log $log): a file is not whole"
        cat "$work/validate-$attempt.log"
        exit 1
      }
    elif [ $status -eq 0 ]; then
      finished=1
      break
    else
      echo "attempt $attempt: the driver failed with status $status instead of resuming:"
      tail -20 "$log"
      exit 1
    fi
  done
  [ $finished -eq 1 ] || { echo "round $rounds: the killed run never finished"; exit 1; }
  "$checker" validate "$work/killed"
  "$checker" compare "$work/reference" "$work/killed"
  [ $kills -ge "$kills_wanted" ] && break
done
echo "killed $kills times ($outside from outside at random moments, $inside inside file writes) in $rounds runs, resumed each time"
