// Replays inputs through a fuzz harness without libFuzzer: every file named on the command line,
// and every file in the folders named there (not recursively), once each, in name order. The
// normal test suite runs each harness this way over its seed corpus and its regression inputs
// (tests/fuzz/CMakeLists.txt), so an input that once crashed posefree is tried on every build.
// A crash fails the test; a folder that does not exist or holds no file is an error too, so a
// mistyped path cannot pass by replaying nothing, except after `--optional` (the regression
// folders, which exist once a finding has been kept).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_input.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s FILE_OR_FOLDER... [--optional FOLDER...]\n", argv[0]);
    return 2;
  }
  std::vector<fs::path> inputs;
  bool optional = false;
  for (int i = 1; i < argc; ++i) {
    const fs::path arg = argv[i];
    if (arg == "--optional") {
      optional = true;
      continue;
    }
    if (optional && !fs::exists(arg)) continue;
    if (fs::is_regular_file(arg)) {
      inputs.push_back(arg);
      continue;
    }
    if (!fs::is_directory(arg)) {
      std::fprintf(stderr, "error: %s is neither a file nor a folder\n", arg.c_str());
      return 1;
    }
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(arg))
      if (entry.is_regular_file() && entry.path().filename().string().front() != '.')
        files.push_back(entry.path());
    if (files.empty()) {
      std::fprintf(stderr, "error: folder %s holds no input\n", arg.c_str());
      return 1;
    }
    std::sort(files.begin(), files.end());
    inputs.insert(inputs.end(), files.begin(), files.end());
  }
  for (const fs::path& path : inputs) {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    if (!in.good() && !in.eof()) {
      std::fprintf(stderr, "error: cannot read %s\n", path.c_str());
      return 1;
    }
    std::fprintf(stderr, "replaying %s (%zu bytes)\n", path.c_str(), bytes.size());
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  }
  std::fprintf(stderr, "%zu inputs replayed without a crash\n", inputs.size());
  return 0;
}
