// Integrity of a checkpoint or policy file before LibTorch reads it. They are zip archives (of
// pickles, tensors and TorchScript source) whose entries LibTorch 1.13 reads without checking
// their CRC-32, and its TorchScript parser crashed the process on a file with one byte changed
// in such an entry (found by fuzzing: docs/reliability.md). A damaged file is an error here,
// naming the entry, instead.
#pragma once

#include <filesystem>
#include <stdexcept>

namespace posefree {

struct ArchiveError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Checks the zip structure (end record, central directory, local headers within the file) and
// the CRC-32 of every stored entry. Throws ArchiveError naming the file and what is wrong.
void check_archive_integrity(const std::filesystem::path& path);

}  // namespace posefree
