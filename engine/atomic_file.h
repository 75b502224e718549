// Whole-file writes that a crash cannot leave half done: the bytes go to PATH.tmp, which is then
// renamed over PATH (atomic on POSIX within one file system), so a reader, or a run resuming
// after a kill, finds the old file or the new one, never a mix. There is no fsync: a power cut
// may still lose the new file. Used for checkpoints, results and annotation files.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string_view>

namespace posefree {

// Thrown when the file cannot be written or renamed into place; the message names the file and
// the reason. PATH.tmp is removed and an existing PATH is left untouched.
struct AtomicWriteError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Writes `bytes` to `path` atomically. The folder must exist.
void write_file_atomically(const std::filesystem::path& path, std::string_view bytes);

}  // namespace posefree
