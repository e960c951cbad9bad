#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ (clang, -fsanitize=fuzzer,address,undefined, -O1, line tables
# only) in their own tree and runs each for the given time, JOBS of them at a time, starting from its committed seed corpus
# (fuzz/corpus/<harness>, copied: the working corpus grows in the build tree). Any finding (crash,
# sanitizer report, leak, slow input, broken invariant, an exception outside the loaders' contract)
# fails the run and leaves the input in <build dir>/findings/. It first regenerates the seeds into
# the build tree, under AddressSanitizer and LeakSanitizer, as a check of the writers.
# Usage: scripts/fuzz.sh [seconds per harness, default 30] [harness ...]
#   FUZZ_BUILD_DIR  build tree (default build-fuzz)
#   JOBS            parallel compile jobs and harnesses run at once (default: the number of cores)
# Prints one line per harness: executions, seconds, corpus size, and writes them to
# <build dir>/fuzz-summary.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
shift || true
dir=${FUZZ_BUILD_DIR:-build-fuzz}
jobs=${JOBS:-$(nproc 2>/dev/null || echo 2)}
all=(fuzz_npy fuzz_checkpoint_restore fuzz_archive fuzz_teacher_cache fuzz_config)
harnesses=("$@")
[ ${#harnesses[@]} -eq 0 ] && harnesses=("${all[@]}")

command -v clang++ >/dev/null || { echo "[fuzz] clang++ not found (Debian: apt-get install clang libclang-rt-dev)" >&2; exit 1; }
cmake -S . -B "$dir" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCIDER_BUILD_FUZZERS=ON -DCIDER_BUILD_TESTS=OFF -DCIDER_BUILD_EXAMPLES=OFF -DCIDER_BUILD_BENCHMARKS=OFF -DCIDER_NATIVE=OFF >/dev/null
cmake --build "$dir" -j"$jobs" --target fuzz_make_seeds "${harnesses[@]}"

export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
rm -rf "$dir/seeds"
"$dir/fuzz/fuzz_make_seeds" "$dir/seeds" >/dev/null

mkdir -p "$dir/findings" "$dir/corpus" "$dir/logs"
summary="$dir/fuzz-summary.txt"
: >"$summary"
# One harness, single-threaded; prints its summary line and returns its status.
run_harness() {
  local h=$1 corpus="$dir/corpus/$1" log="$dir/logs/$1.log" status=0 runs
  mkdir -p "$corpus"
  cp -n fuzz/corpus/"$h"/* "$corpus"/ 2>/dev/null || true
  # -timeout: one input may take at most 10 s; -rss_limit_mb / -malloc_limit_mb turn a runaway
  # allocation (metadata trusted before it is checked) into a finding.
  "$dir/fuzz/$h" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 -print_final_stats=1 \
    -artifact_prefix="$dir/findings/$h-" "$corpus" >"$log" 2>&1 || status=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  echo "$h: ${runs:-?} executions in $seconds s, corpus $(ls "$corpus" | wc -l) inputs, exit $status" >"$log.summary"
  return "$status"
}
failed=0
pids=()
names=()
for h in "${harnesses[@]}"; do
  run_harness "$h" &
  pids+=($!)
  names+=("$h")
  if [ ${#pids[@]} -ge "$jobs" ]; then
    wait "${pids[0]}" || true
    pids=("${pids[@]:1}")
  fi
done
wait || true
for h in "${names[@]}"; do
  line=$(cat "$dir/logs/$h.log.summary")
  echo "[fuzz] $line" | tee -a "$summary"
  case "$line" in
    *"exit 0") ;;
    *) failed=1
       echo "[fuzz] $h found a problem; the log ends:" >&2
       tail -40 "$dir/logs/$h.log" >&2 ;;
  esac
done
[ "$failed" -eq 0 ] || { echo "[fuzz] FAILED: findings in $dir/findings" >&2; exit 1; }
echo "[fuzz] no findings"
