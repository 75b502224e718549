#!/usr/bin/env bash
# Fuzzes every parser of user files (tests/fuzz; docs/reliability.md, "Fuzzing") for SECONDS each.
#   tools/fuzz.sh SECONDS [TARGET...]     e.g. tools/fuzz.sh 600, tools/fuzz.sh 60 fuzz_mesh_ply
# Builds the libFuzzer harnesses with clang, AddressSanitizer and UndefinedBehaviorSanitizer in
# build-fuzz/ (CMake option POSEFREE_FUZZ), then runs each from its seed corpus (tests/fuzz/corpus)
# with the inputs it found before (build-fuzz/corpus, kept between runs). A crash, a hang (over
# 10 s for one input) or an input that needs more than 2 GiB stops that harness; its input is
# copied to tests/fuzz/regressions/TARGET/, which the normal test suite then replays
# (ctest -L fuzz_replay), and the script exits 1 once every harness has run. Prints executions and
# coverage per harness, and writes them to build-fuzz/fuzz_report.tsv. FUZZ_JOBS=N runs N
# harnesses at a time (default 1). fuzz_checkpoint runs last, by mutation, from the normal build
# (build/, tools/build.sh), since clang cannot build it.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
if [ $# -lt 1 ] || ! [[ "$1" =~ ^[0-9]+$ ]]; then
  echo "usage: tools/fuzz.sh SECONDS [TARGET...]   (each harness runs SECONDS; see tests/fuzz)" >&2
  exit 2
fi
seconds=$1
shift
command -v clang++ >/dev/null || { echo "error: clang++ not found: run tools/setup.sh" >&2; exit 1; }

cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DPOSEFREE_FUZZ=ON -DBUILD_TESTING=OFF >/dev/null
cmake --build build-fuzz -j "$(nproc)" --target fuzz_targets

# build-fuzz/fuzz_targets.txt: one line per harness, its name and its seed folders.
mapfile -t lines < build-fuzz/fuzz_targets.txt
report=build-fuzz/fuzz_report.tsv
rows=build-fuzz/report_rows
rm -rf "$rows" && mkdir -p "$rows"

# fuzz_one TARGET SEEDS...: runs one harness and writes its report row to $rows/TARGET.tsv.
fuzz_one() {
  local target=$1
  shift
  local work=build-fuzz/corpus/$target artifacts=build-fuzz/artifacts/$target
  local log=build-fuzz/$target.log status=0
  mkdir -p "$work" "$artifacts"
  echo "fuzz: $target for ${seconds} s (log: $log)"
  # -rss_limit_mb / -malloc_limit_mb: an input that makes a parser allocate 2 GiB is a finding.
  # Leaks inside third-party libraries are suppressed as in the sanitizer suite (the file says which).
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 \
    LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0" \
    "build-fuzz/tests/fuzz/$target" "$work" "$@" -max_total_time="$seconds" -timeout=10 \
    -rss_limit_mb=2048 -malloc_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
    -artifact_prefix="$artifacts/" > "$log" 2>&1 || status=$?
  local stats execs rate cov ft corpus finding=none
  stats=$(grep -E '^#[0-9]+.*(DONE|cov:)' "$log" | tail -1 || true)
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  rate=$(grep -oE 'stat::average_exec_per_sec: *[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  cov=$(grep -oE 'cov: [0-9]+' <<< "$stats" | grep -oE '[0-9]+' || echo 0)
  ft=$(grep -oE 'ft: [0-9]+' <<< "$stats" | grep -oE '[0-9]+' || echo 0)
  corpus=$(find "$work" -type f | wc -l)
  if [ "$status" -ne 0 ]; then
    finding=$(ls -t "$artifacts" 2>/dev/null | head -1)
    finding=${finding:-"exit $status, no artifact (see $log)"}
    if [ -f "$artifacts/$finding" ]; then
      mkdir -p "tests/fuzz/regressions/$target"
      cp "$artifacts/$finding" "tests/fuzz/regressions/$target/"
      echo "fuzz: $target: FINDING $finding, kept in tests/fuzz/regressions/$target/ (see $log)" >&2
    else
      echo "fuzz: $target: FAILED ($finding)" >&2
    fi
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$target" "$seconds" "$execs" "$rate" "$cov" "$ft" \
    "$corpus" "$finding" > "$rows/$target.tsv"
}

# FUZZ_JOBS harnesses at a time (default 1: each gets a whole core on a small machine).
jobs=${FUZZ_JOBS:-1}
for line in "${lines[@]}"; do
  read -r target seeds <<< "$line"
  if [ $# -gt 0 ] && ! printf '%s\n' "$@" | grep -qx "$target"; then continue; fi
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  # shellcheck disable=SC2086  # seeds: folder names without spaces, one word each
  fuzz_one "$target" $seeds &
done
wait

# fuzz_checkpoint: LibTorch's headers do not compile with clang, so it is the normal (GCC) build's
# replay binary with random mutations instead of libFuzzer (tests/fuzz/replay_main.cpp,
# --mutate; no coverage figures). A crash leaves its input in build-fuzz/mutate/mutate_last_input, copied to the regressions.
checkpoint=build/tests/fuzz/fuzz_checkpoint
if { [ $# -eq 0 ] || printf '%s\n' "$@" | grep -qx fuzz_checkpoint; } && [ -x "$checkpoint" ]; then
  echo "fuzz: fuzz_checkpoint for ${seconds} s by mutation (log: build-fuzz/fuzz_checkpoint.log)"
  mkdir -p build-fuzz/mutate && status=0
  (cd build-fuzz/mutate && "$root/$checkpoint" --mutate "$seconds" "$root/tests/fuzz/corpus/fuzz_checkpoint") \
    > build-fuzz/fuzz_checkpoint.log 2>&1 || status=$?
  execs=$(grep -oE '^[0-9]+ mutated inputs' build-fuzz/fuzz_checkpoint.log | grep -oE '^[0-9]+' || echo 0)
  finding=none
  if [ "$status" -ne 0 ]; then
    name=crash-mutated-$(sha1sum build-fuzz/mutate/mutate_last_input | cut -c1-12)
    mkdir -p tests/fuzz/regressions/fuzz_checkpoint
    cp build-fuzz/mutate/mutate_last_input "tests/fuzz/regressions/fuzz_checkpoint/$name.pt"
    finding=$name
    echo "fuzz: fuzz_checkpoint: FINDING (exit $status), kept in tests/fuzz/regressions/fuzz_checkpoint/" >&2
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' fuzz_checkpoint "$seconds" "$execs" "$((execs / seconds))" - - 1 \
    "$finding" > "$rows/fuzz_checkpoint.tsv"
fi

printf 'target\tseconds\texecs\texecs_per_s\tcoverage\tfeatures\tcorpus\tfinding\n' > "$report"
cat "$rows"/*.tsv >> "$report" 2>/dev/null || true
column -t -s $'\t' "$report"
# Exit 1 when any harness had a finding.
! cut -f8 "$report" | tail -n +2 | grep -qvx none
