#!/usr/bin/env bash
# A soak: one long continual run in the background, with its resident memory and open file
# descriptors sampled every few seconds into a CSV, to show that they stay flat (issue 13).
# Usage: scripts/soak.sh [options] [-- extra cider_continual run arguments]
#   --driver PATH     the driver (default build/examples/continual/cider_continual)
#   --out DIR         run directory (default runs/soak); the samples go to DIR.soak.csv
#   --interval SEC    seconds between samples (default 10)
# Default run: cider on 6 PointReach tasks at 20000 env steps per stage (about an hour here);
# extra arguments after -- replace it, e.g. -- --suite bullet --preset quick.
# The CSV has: unix time, seconds since start, RSS in KiB, open file descriptors, threads.
# Pin it like every long job on a shared machine: taskset -c 0 nice -n 10 scripts/soak.sh ...
# The script returns when the run ends and prints the first and last samples and the peaks.
set -euo pipefail
cd "$(dirname "$0")/.."
driver=build/examples/continual/cider_continual
out=runs/soak
interval=10
while [ $# -gt 0 ]; do
  case $1 in
    --driver) driver=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --interval) interval=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "soak.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
run_args=(--method cider --suite point_reach --tasks 6 --steps 20000 --seed 1)
[ $# -gt 0 ] && run_args=("$@")
[ -x "$driver" ] || { echo "soak.sh: no driver at $driver (build it: cmake --build build --target cider_continual)" >&2; exit 1; }

mkdir -p "$(dirname "$out")"
csv="$out.soak.csv"
log="$out.soak.log"
"$driver" run "${run_args[@]}" --out "$out" >"$log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true' INT TERM
echo "unix_time,seconds,rss_kib,open_fds,threads" >"$csv"
start=$(date +%s)
echo "[soak] pid $pid, samples every ${interval} s in $csv, log in $log"
while kill -0 "$pid" 2>/dev/null; do
  now=$(date +%s)
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  threads=$(awk '/^Threads:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  fds=$(ls "/proc/$pid/fd" 2>/dev/null | wc -l)
  [ -n "$rss" ] && echo "$now,$((now - start)),$rss,$fds,$threads" >>"$csv"
  sleep "$interval"
done
status=0
wait "$pid" || status=$?
echo "[soak] run ended with status $status after $(( $(date +%s) - start )) s"
awk -F, 'NR == 2 {first = $0} NR > 1 {last = $0; if ($3 > rss) rss = $3; if ($4 > fds) fds = $4}
         END {print "[soak] first sample: " first "\n[soak] last sample:  " last "\n[soak] peak RSS " rss " KiB, peak fds " fds}' "$csv"
exit "$status"
