// Whole-file writes that a crash cannot leave half done: the bytes go to PATH.tmp, which is then
// renamed over PATH (atomic on POSIX within one file system), so a reader, or a run resuming
// after a kill, finds the old file or the new one, never a mix. PATH.tmp is fsync-ed before the
// rename and the folder after it, so that a power cut leaves one of the two as well. Used for
// every file posefree writes whole: checkpoints, results, annotations, JSON and CSV reports,
// images and charts (not the append-only metrics log).
#pragma once

#include <filesystem>
#include <functional>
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

// For writers that need a file name of their own (libpng, PLplot): write_tmp(TMP) writes the
// whole file to TMP (PATH.tmp), which then replaces PATH. If write_tmp throws, TMP is removed
// and the exception goes on; PATH is untouched either way until the rename. A PATH that is a
// device or a pipe (/dev/stdout) is written directly.
void replace_file_atomically(const std::filesystem::path& path,
                             const std::function<void(const std::filesystem::path& tmp)>& write_tmp);

}  // namespace posefree
