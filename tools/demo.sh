#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine, end to end: install the dependencies, build, and
# profile the batched renderer on the built-in toy figure against CPU rasterisation and the
# conventional one-pose-per-submission path. Results: out/bench_render.json and charts
# out/bench_render_<res>px.png; the table is printed.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
tools/build.sh
mkdir -p out
build/tools/posefree bench render --json out/bench_render.json --chart out/bench_render.png "$@"
