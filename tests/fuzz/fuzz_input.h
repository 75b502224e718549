// What every libFuzzer harness of tests/fuzz shares (docs/reliability.md, "Fuzzing"). A harness
// hands one input to one of posefree's parsers, the way a command would: as a file where the
// parser reads files (the file's name picks the format, as on the command line). The outcome
// wanted for any input is a value or an exception derived from std::exception (the message a
// command prints); anything else — a crash, an abort, a sanitizer report, a hang, a runaway
// allocation — is a finding.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string_view>

namespace posefree::fuzz {

// Writes the input to `name` in this process's scratch folder (created on first use, removed at
// exit) and returns its path. `name` may hold folders ("test/000001/scene_gt.json").
std::filesystem::path write_input(std::string_view name, const uint8_t* data, size_t size);

// The scratch folder itself.
const std::filesystem::path& scratch_dir();

// Silences posefree's logging: warnings about odd but accepted input would flood the fuzzer.
void quiet_logging();

// Runs a parser on one input: its value or its error (std::exception: what a command prints) are
// both the outcomes wanted; anything else escapes to the fuzzer as a finding.
template <typename Parse>
int parse_one(Parse&& parse) {
  static const bool quiet = (quiet_logging(), true);
  (void)quiet;
  try {
    parse();
  } catch (const std::exception&) {
  }
  return 0;
}

}  // namespace posefree::fuzz

// Every harness defines this (libFuzzer's entry point); tests/fuzz/replay_main.cpp calls it
// for the files of the seed corpus and the regression inputs in the normal test suite.
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
