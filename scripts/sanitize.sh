#!/usr/bin/env bash
# The unit tests (every tests/test_*.cpp executable) under AddressSanitizer, LeakSanitizer and
# UndefinedBehaviorSanitizer, in their own build tree: -O1 with line tables only (-g1: file and
# line in every report, a quarter less compile time than -g; see OPT), without -march=native, no examples,
# benchmarks or snippets, so that CI can afford it. Any sanitizer report fails the run.
# Usage: scripts/sanitize.sh [build dir, default build-asan]
#   JOBS     parallel compile and test jobs (default: the number of cores)
#   TIMEOUT  seconds for the build and the tests together (default 1500)
#   SANITIZE_TARGETS  the test executables to build and run, space-separated (default: every
#            tests/test_*.cpp)
#   TESTS    a CTest -R regex to run fewer of their tests
#   EXCLUDE  a CTest -E regex of tests to leave out
#   OPT      optimisation and debug flags (default "-O1 -g1"; CI's loader tests use "-O0 -g1",
#            which compiles in 40% less time and runs them in seconds)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build-asan}
jobs=${JOBS:-$(nproc 2>/dev/null || echo 2)}
limit=${TIMEOUT:-1500}
opt=${OPT:-"-O1 -g1"}
sanitizers="-fsanitize=address,undefined"

targets=()
if [ -n "${SANITIZE_TARGETS:-}" ]; then
  read -r -a targets <<<"$SANITIZE_TARGETS"
else
  for source in tests/test_*.cpp; do targets+=("$(basename "$source" .cpp)"); done
fi
alternatives=$(IFS='|'; echo "${targets[*]}")
tests=${TESTS:-"^($alternatives):"}  # CTest names are "<executable>:<test case>"

cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$opt" -DCIDER_NATIVE=OFF \
  -DCIDER_BUILD_EXAMPLES=OFF -DCIDER_BUILD_BENCHMARKS=OFF \
  -DCMAKE_CXX_FLAGS="$sanitizers -fno-sanitize-recover=undefined -fno-omit-frame-pointer" \
  -DCMAKE_EXE_LINKER_FLAGS="$sanitizers" >/dev/null

export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
start=$(date +%s)
timeout --foreground "$limit" bash -c '
  set -euo pipefail
  dir=$1 jobs=$2 tests=$3 exclude=$4
  shift 4
  cmake --build "$dir" -j"$jobs" --target "$@"
  cd "$dir"
  if [ -n "$exclude" ]; then
    ctest -j"$jobs" -R "$tests" -E "$exclude" --output-on-failure
  else
    ctest -j"$jobs" -R "$tests" --output-on-failure
  fi
' sanitize "$dir" "$jobs" "$tests" "${EXCLUDE:-}" "${targets[@]}"
echo "[sanitize] passed in $(( $(date +%s) - start )) s"
