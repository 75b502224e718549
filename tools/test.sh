#!/usr/bin/env bash
# Builds and runs the test suite: GoogleTest under ctest, Vulkan validation on.
#   tools/test.sh              Release build in build/ (tools/build.sh), the whole suite
#   tools/test.sh --sanitize   AddressSanitizer + UndefinedBehaviorSanitizer build in build-asan/,
#                              the whole suite (any report fails the test that raised it)
#   tools/test.sh --tsan       ThreadSanitizer build in build-tsan/, the tests of the code
#                              without LibTorch (label torch_free; docs/reliability.md says why)
# Further arguments go to ctest (e.g. -R test_cpu_raster). The LM-O tests read the sample named by
# -DPOSEFREE_LMO_DIR=... (default in tests/CMakeLists.txt); without it they are reported skipped,
# naming tools/get_data.sh lmo, and the rest still run.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

mode=release
case "${1:-}" in
  --sanitize) mode=address; shift ;;
  --tsan) mode=thread; shift ;;
  -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
esac

if [[ $mode == release ]]; then
  tools/build.sh
  # Each GoogleTest binary reports its cases into build/test-results/, counted at the end: how
  # many of them ran and how many were skipped (and why: the LM-O sample missing, mostly).
  rm -rf build/test-results
  rc=0
  GTEST_OUTPUT="xml:$root/build/test-results/" ctest --test-dir build --output-on-failure -j 2 "$@" || rc=$?
  [ -d build/test-results ] && python3 tools/count_test_cases.py build/test-results
  exit "$rc"
fi

dir=build-asan
[[ $mode == thread ]] && dir=build-tsan
cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DPOSEFREE_SANITIZE="$mode" >/dev/null
supp="$root/tests/sanitizers"

if [[ $mode == address ]]; then
  cmake --build "$dir" -j "$(nproc)"
  # Leaks are checked (LeakSanitizer) with the third-party ones suppressed by library; ODR checks
  # are off because Debian's libdraco carries its own copy of tinygltf's symbols (engine/CMakeLists.txt).
  export ASAN_OPTIONS="detect_leaks=1:detect_odr_violation=0:strict_string_checks=1:check_initialization_order=1:detect_stack_use_after_return=1"
  export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
  exec ctest --test-dir "$dir" --output-on-failure -j 2 "$@"
fi

# ThreadSanitizer, on the tests of the code without LibTorch (label torch_free): LibTorch's thread
# pool is GCC's libgomp, which is not instrumented, so TSan cannot see its barriers. Every thread
# posefree starts itself (engine/parallel_for.h) is checked; reports inside the Vulkan driver,
# which synchronises partly in ways TSan cannot see, are suppressed (tests/sanitizers/tsan.supp).
# POSEFREE_TSAN_TARGETS: the targets to build, when only some tests are run (.ci/run).
read -ra targets <<< "${POSEFREE_TSAN_TARGETS:-torch_free_tests}"
cmake --build "$dir" -j "$(nproc)" --target "${targets[@]}"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"
exec ctest --test-dir "$dir" --output-on-failure -j 2 -L torch_free "$@"
