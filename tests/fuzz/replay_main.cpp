// Replays inputs through a fuzz harness without libFuzzer: every file named on the command line,
// and every file in the folders named there (not recursively), once each, in name order. The
// normal test suite runs each harness this way over its seed corpus and its regression inputs
// (tests/fuzz/CMakeLists.txt), so an input that once crashed posefree is tried on every build.
// A crash fails the test; a folder that does not exist or holds no file is an error too, so a
// mistyped path cannot pass by replaying nothing, except after `--optional` (the regression
// folders, which exist once a finding has been kept).
//
// `--mutate SECONDS FILE_OR_FOLDER...` fuzzes without libFuzzer, for the harness clang cannot
// build (fuzz_checkpoint: LibTorch's headers; docs/reliability.md): for SECONDS it hands the
// harness random mutations of the inputs (bit flips, overwritten, inserted, deleted and repeated
// byte runs, truncation; no coverage guidance), writing each one to mutate_last_input first, so
// that after a crash that file holds the input that caused it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_input.h"

namespace fs = std::filesystem;

namespace {

// One random edit of `bytes`, as a generic mutator would make it.
void mutate(std::string& bytes, std::mt19937_64& rng) {
  const auto pick = [&](size_t n) { return n == 0 ? size_t(0) : size_t(rng() % n); };
  const size_t run = 1 + pick(std::min<size_t>(64, bytes.size() + 1));
  switch (rng() % 6) {
    case 0:
      if (!bytes.empty()) bytes[pick(bytes.size())] ^= char(1u << (rng() % 8));
      break;
    case 1:  // overwrite a run with random bytes or a boundary value
      for (size_t i = pick(bytes.size()), k = 0; k < run && i < bytes.size(); ++i, ++k)
        bytes[i] = rng() % 4 == 0 ? char(0xFF * (rng() % 2)) : char(rng());
      break;
    case 2:
      bytes.insert(pick(bytes.size() + 1), std::string(run, char(rng())));
      break;
    case 3:
      if (!bytes.empty()) bytes.erase(pick(bytes.size()), run);
      break;
    case 4:  // repeat a run elsewhere
      if (!bytes.empty()) {
        const size_t from = pick(bytes.size());
        bytes.insert(pick(bytes.size() + 1), bytes.substr(from, run));
      }
      break;
    default:
      bytes.resize(pick(bytes.size() + 1));
  }
}

int mutate_for(double seconds, const std::vector<std::string>& seeds) {
  std::mt19937_64 rng(std::random_device{}());
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  size_t executions = 0;
  while (elapsed() < seconds) {
    std::string input = seeds[rng() % seeds.size()];
    for (int edits = 1 + int(rng() % 8); edits > 0; --edits) mutate(input, rng);
    std::ofstream("mutate_last_input", std::ios::binary | std::ios::trunc) << input;
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(input.data()), input.size());
    ++executions;
  }
  std::fprintf(stderr, "%zu mutated inputs in %.0f s without a crash\n", executions, elapsed());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s FILE_OR_FOLDER... [--optional FOLDER...]\n"
                         "       %s --mutate SECONDS FILE_OR_FOLDER...\n", argv[0], argv[0]);
    return 2;
  }
  const bool mutating = std::string(argv[1]) == "--mutate";
  double seconds = 0;
  if (mutating) {
    if (argc < 4 || (seconds = std::atof(argv[2])) <= 0) {
      std::fprintf(stderr, "error: --mutate needs SECONDS > 0 and at least one seed\n");
      return 2;
    }
  }
  std::vector<fs::path> inputs;
  bool optional = false;
  for (int i = mutating ? 3 : 1; i < argc; ++i) {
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
  std::vector<std::string> seeds;
  for (const fs::path& path : inputs) {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    if (!in.good() && !in.eof()) {
      std::fprintf(stderr, "error: cannot read %s\n", path.c_str());
      return 1;
    }
    if (mutating) {
      seeds.push_back(bytes);
      continue;
    }
    std::fprintf(stderr, "replaying %s (%zu bytes)\n", path.c_str(), bytes.size());
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  }
  if (mutating) return mutate_for(seconds, seeds);
  std::fprintf(stderr, "%zu inputs replayed without a crash\n", inputs.size());
  return 0;
}
