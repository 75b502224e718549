// The LM-O sample (BOP format) that many tests read: the folder the build names
// (POSEFREE_LMO_DIR, a CMake cache variable: tests/CMakeLists.txt), whether it is there,
// and the skip that every test reading it starts with, so that a clone without the data runs the
// rest of the suite. tools/get_data.sh lmo fetches the sample (README).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace posefree::testing {

// The environment variable POSEFREE_LMO_DIR, when set, overrides the build's folder: run a test
// binary with POSEFREE_LMO_DIR=/nonexistent to see what a clone without the sample runs.
inline const std::filesystem::path& lmo_dir() {
  static const std::filesystem::path dir = [] {
    const char* env = std::getenv("POSEFREE_LMO_DIR");
    return std::filesystem::path(env && *env ? env : POSEFREE_LMO_DIR);
  }();
  return dir;
}

// The folder holds the sample: its models/ and its test/ split.
inline bool have_lmo() {
  static const bool found = std::filesystem::is_directory(lmo_dir() / "models") &&
                            std::filesystem::is_directory(lmo_dir() / "test");
  return found;
}

inline std::string lmo_missing_message() {
  return "LM-O sample not found at " + lmo_dir().string() +
         ": get it with tools/get_data.sh lmo and configure tools/build.sh -DPOSEFREE_LMO_DIR=<path> (README)";
}

}  // namespace posefree::testing

// At the start of a test (or a fixture's SetUp) that reads the LM-O sample: skips it, naming how
// to get the data, when the sample is not there.
#define POSEFREE_SKIP_WITHOUT_LMO()              \
  if (::posefree::testing::have_lmo()) {         \
  } else                                         \
    GTEST_SKIP() << ::posefree::testing::lmo_missing_message()
