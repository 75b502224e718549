// Checkpoint files are checked before LibTorch reads them (train/archive_integrity.h): a damaged
// one is an error naming the entry, never a crash inside LibTorch's parsers.
#include "train/archive_integrity.h"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <string>

#include "tests/scratch_dir.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

// A real policy file: the seed of the checkpoint fuzz harness (tests/fuzz/README.md).
const fs::path kPolicy =
    fs::path(POSEFREE_ASSETS_DIR) / ".." / "tests" / "fuzz" / "corpus" / "fuzz_checkpoint" / "tiny_policy.pt";

const fs::path kCrash = fs::path(POSEFREE_ASSETS_DIR) / ".." / "tests" / "fuzz" / "regressions" /
                       "fuzz_checkpoint" / "crash-mutated-torchscript-source.pt";

std::string read_all(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class ArchiveIntegrity : public ::testing::Test {
 protected:
  std::string error_of(const std::string& bytes) const {
    const fs::path path = scratch_.path() / "policy.pt";
    std::ofstream(path, std::ios::binary) << bytes;
    try {
      check_archive_integrity(path);
    } catch (const ArchiveError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path.string()), std::string::npos) << what;
      return what;
    }
    return "no error";
  }
  testing::ScratchDir scratch_{"posefree_test_archive_integrity"};
};

TEST_F(ArchiveIntegrity, AnIntactPolicyFilePasses) {
  EXPECT_NO_THROW(check_archive_integrity(kPolicy));
}

TEST_F(ArchiveIntegrity, DamageIsNamed) {
  const std::string good = read_all(kPolicy);
  ASSERT_GT(good.size(), 100000u);
  // One byte of TorchScript source changed, in a stored entry and in a deflated one (the
  // file that crashed LibTorch's parser: tests/fuzz/regressions/fuzz_checkpoint).
  std::string source = good;
  const size_t at = source.find("__parameters__");
  ASSERT_NE(at, std::string::npos);
  source[at + 3] ^= 0x20;
  std::string e = error_of(source);
  EXPECT_NE(e.find("is damaged: entry 'archive/code/__torch__"), std::string::npos) << e;
  EXPECT_NE(e.find("does not match its CRC-32"), std::string::npos) << e;
  e = error_of(read_all(kCrash));
  EXPECT_NE(e.find("does not match its CRC-32"), std::string::npos) << e;
  // A tensor's bytes changed.
  std::string tensor = good;
  tensor[tensor.size() / 4] ^= 0x01;
  EXPECT_NE(error_of(tensor).find("does not match its CRC-32"), std::string::npos);
  // Cut short, cut to nothing, not an archive.
  EXPECT_NE(error_of(good.substr(0, good.size() - 100)).find("is damaged"), std::string::npos);
  EXPECT_NE(error_of("").find("too short to be a zip archive"), std::string::npos);
  EXPECT_NE(error_of(std::string(4096, 'x')).find("no zip end record"), std::string::npos);
}

}  // namespace
}  // namespace posefree
