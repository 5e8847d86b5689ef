#!/usr/bin/env bash
# Installs what is needed, builds, and runs the whole test suite (the README's test command).
#   scripts/test.sh [ctest args...]              Release build in build/
#   scripts/test.sh --sanitize [ctest args...]   ASan + UBSan build of everything in
#                                                build-sanitize/ (the release check;
#                                                docs/testing.md)
#   scripts/test.sh --sanitize-core [ctest args...]
#                                                ASan + UBSan build of the torch-free
#                                                libraries and their tests (-DVSL_TORCH=OFF)
#                                                in build-sanitize-core/ (CI: .ci/run)
# --werror (first) turns compiler warnings into errors (-DVSL_WERROR=ON; CI uses it).
set -euo pipefail
cd "$(dirname "$0")/.."
werror=OFF
if [ "${1:-}" = "--werror" ]; then
  werror=ON
  shift
fi
mode=release
case "${1:-}" in
  --sanitize) mode=sanitize; shift ;;
  --sanitize-core) mode=sanitize-core; shift ;;
esac
# Passed every time (not only when ON) so that a build directory configured by CI does not
# keep -Werror for a later local run.
common=(--cmake "-DVSL_WERROR=$werror")
if [ "$mode" = release ]; then
  scripts/setup.sh "${common[@]}" build
  cd build
  exec ctest --output-on-failure -j2 --timeout 900 "$@"
fi
if [ "$mode" = sanitize ]; then
  dir=build-sanitize
  scripts/setup.sh "${common[@]}" --cmake -DVSL_SANITIZE=ON \
    --cmake -DCMAKE_BUILD_TYPE=RelWithDebInfo "$dir"
else
  # The torch-free core only: LibTorch translation units are the slow part of an
  # instrumented build, and the suppressions below then cover only SUMO and PLplot.
  dir=build-sanitize-core
  scripts/setup.sh "${common[@]}" --cmake -DVSL_SANITIZE=ON --cmake -DVSL_TORCH=OFF \
    --cmake -DCMAKE_BUILD_TYPE=RelWithDebInfo "$dir"
fi
supp="$PWD/tests/sanitize"
# Third-party libraries not built with ASan keep process-lifetime allocations; their leak
# reports (and only those, by library name) are suppressed in tests/sanitize/*.supp.
# Nothing of ours is suppressed.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=0"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
cd "$dir"
exec ctest --output-on-failure -j2 --timeout 1800 "$@"
