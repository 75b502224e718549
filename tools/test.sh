#!/usr/bin/env bash
# Builds (Release) and runs the test suite: GoogleTest under ctest, Vulkan validation on.
# The LM-O tests read the sample named by -DPOSEFREE_LMO_DIR=... (via build.sh; default in tests/CMakeLists.txt); without
# the sample they are reported skipped, naming tools/get_data.sh lmo, and the rest still run.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh
ctest --test-dir build --output-on-failure -j 2
