#!/usr/bin/env bash
# cider_continual --tensorboard killed with SIGKILL and re-run until it finishes: after every kill
# the metrics folder must be readable (every whole record's CRCs right, decoded, no step twice; at
# most a record or line cut short at the end), and at the end it must hold the values of an
# uninterrupted run, each step once. Half of the kills come from outside at a random moment, half
# from inside at a random step of a file write (CIDER_TEST_CRASH_AT_WRITE_STEP, cider/detail/fs.hpp:
# a checkpoint, an archive, or one of the two metrics files, left half-written).
# Usage: driver_kill_resume.sh DRIVER WORK [kills, default 8] [random seed, default 1]
set -euo pipefail
driver=$1 work=$2
kills_wanted=${3:-8}
RANDOM=${4:-1}
check="python3 $(dirname "$0")/check_events.py"
args=(run --method cider --suite point_reach --tasks 3 --preset quick --steps 300 --seed 3)

rm -rf "$work"
mkdir -p "$work"
start=$(date +%s%N)
"$driver" "${args[@]}" --out "$work/reference" --tensorboard "$work/tb-reference" >"$work/reference.log" 2>&1 ||
  { cat "$work/reference.log"; exit 1; }
reference_ms=$(( ($(date +%s%N) - start) / 1000000 ))
$check "$work/tb-reference/cider-s3"

kills=0 attempt=0
while :; do
  attempt=$((attempt + 1))
  [ $attempt -le 80 ] || { echo "no end after $attempt attempts"; exit 1; }
  log="$work/attempt-$attempt.log"
  status=0
  if [ $kills -ge "$kills_wanted" ]; then
    "$driver" "${args[@]}" --out "$work/killed" --tensorboard "$work/tb" >"$log" 2>&1 || status=$?
  elif [ $((attempt % 2)) -eq 0 ]; then
    CIDER_TEST_CRASH_AT_WRITE_STEP=$(( RANDOM % 400 + 1 )) \
      "$driver" "${args[@]}" --out "$work/killed" --tensorboard "$work/tb" >"$log" 2>&1 || status=$?
  else
    delay_ms=$(( (RANDOM * 32768 + RANDOM) % (reference_ms + 1) ))
    "$driver" "${args[@]}" --out "$work/killed" --tensorboard "$work/tb" >"$log" 2>&1 &
    pid=$!
    sleep "$(printf '%d.%03d' $((delay_ms / 1000)) $((delay_ms % 1000)))"
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || status=$?
  fi
  if [ $status -eq 137 ]; then
    kills=$((kills + 1))
    if compgen -G "$work/tb/cider-s3/events.out.tfevents.*" >/dev/null; then
      $check "$work/tb/cider-s3" --partial || { echo "after kill $kills (attempt $attempt, log $log)"; exit 1; }
    fi
    continue
  fi
  [ $status -eq 0 ] || { echo "attempt $attempt ended with status $status"; cat "$log"; exit 1; }
  [ $kills -ge "$kills_wanted" ] && break
  rm -rf "$work/killed" "$work/tb"  # it finished before being killed: again, from the start
done
$check "$work/tb/cider-s3" --same-as "$work/tb-reference/cider-s3"
echo "$kills kills in $attempt attempts: the metrics folder holds the uninterrupted run's values, each step once"
