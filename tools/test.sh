#!/usr/bin/env bash
# Builds (Release) and runs the test suite: GoogleTest under ctest, Vulkan validation on.
# The LINEMOD tests read ../shared/data/lmo (override with -DPOSEFREE_LMO_DIR=... via build.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/build.sh
ctest --test-dir build --output-on-failure -j 2
