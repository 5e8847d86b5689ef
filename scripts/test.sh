#!/usr/bin/env bash
# Installs what is needed, builds, and runs the whole test suite (the README's test command).
#   scripts/test.sh [ctest args...]              Release build in build/
#   scripts/test.sh --sanitize [ctest args...]   ASan + UBSan build of everything in
#                                                build-sanitize/ (README, "Hardening")
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--sanitize" ]; then
  shift
  scripts/setup.sh --cmake -DVSL_SANITIZE=ON --cmake -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    build-sanitize
  supp="$PWD/tests/sanitize"
  # LibTorch is not built with ASan; its own reports (and only those, by library name) are
  # suppressed in tests/sanitize/*.supp. Nothing of ours is suppressed.
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=0"
  export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
  cd build-sanitize
  exec ctest --output-on-failure -j2 --timeout 1800 "$@"
fi
scripts/setup.sh build
cd build
ctest --output-on-failure -j2 --timeout 900 "$@"
