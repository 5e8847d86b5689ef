#!/usr/bin/env bash
# Fuzzes every parser that takes outside data with libFuzzer (clang, ASan + UBSan):
#   config  TOML configs with --set overrides (env and planner schemas)
#   tse     the TSE CSV, planned on when it parses
#   pings   the pings CSV
#   policy  the TorchScript policy loader and its contract checks
# Usage: scripts/fuzz.sh [seconds-per-target] [target...]   (default 60 s, all targets)
# Builds in build-fuzz/; the growing corpora live in build-fuzz/corpus/<t> (seeded from
# tests/fuzz/corpus/<t>); a crash is saved under build-fuzz/crashes/<t>/ and the script
# exits 1. Fix it, then copy the input to tests/fuzz/regressions/<t>/: the normal suite
# replays it (tests/fuzz/fuzz_replay_test.cc).
set -euo pipefail
cd "$(dirname "$0")/.."
SECS="${1:-60}"
shift || true
TARGETS=("$@")
[ "${#TARGETS[@]}" -gt 0 ] || TARGETS=(config tse pings policy)
scripts/setup.sh --deps-only --with clang-14 --with libclang-rt-14-dev
CXX_CLANG="$(command -v clang++-14 || command -v clang++)"
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER="$CXX_CLANG" -DVSL_FUZZ=ON -DVSL_BUILD_TESTS=OFF >/dev/null
cmake --build build-fuzz -j "${VSL_JOBS:-2}" --target "${TARGETS[@]/#/fuzz_}"
# LibTorch is not built with ASan: its process-lifetime allocations are not ours
# (tests/sanitize/lsan.supp).
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitize/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
status=0
for t in "${TARGETS[@]}"; do
  # Crashes of earlier runs were fixed and moved to tests/fuzz/regressions/ (see above).
  rm -rf "build-fuzz/crashes/$t"
  mkdir -p "build-fuzz/corpus/$t" "build-fuzz/crashes/$t"
  log="build-fuzz/fuzz_$t.log"
  rc=0
  "build-fuzz/fuzz_$t" -max_total_time="$SECS" -timeout=20 -rss_limit_mb=4096 \
    -artifact_prefix="build-fuzz/crashes/$t/" "build-fuzz/corpus/$t" "tests/fuzz/corpus/$t" \
    > "$log" 2>&1 || rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  [ -n "$execs" ] || execs=$(grep -Eo '^#[0-9]+' "$log" | tail -1 | tr -d '#')
  crashes=$(find "build-fuzz/crashes/$t" -type f | wc -l)
  cov=$(grep -Eo 'cov: [0-9]+' "$log" | tail -1 | grep -Eo '[0-9]+' || echo 0)
  echo "fuzz target=$t seconds=$SECS execs=${execs:-0} coverage=$cov crashes=$crashes rc=$rc"
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    status=1
    tail -40 "$log"
  fi
done
exit "$status"
