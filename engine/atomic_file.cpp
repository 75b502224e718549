#include "engine/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

namespace posefree {

namespace fs = std::filesystem;

namespace {

// fsync of a file or folder by name; 0 or the errno.
int sync_path(const fs::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return errno;
  const int error = ::fsync(fd) == 0 ? 0 : errno;
  ::close(fd);
  return error;
}

}  // namespace

void replace_file_atomically(const fs::path& path, const std::function<void(const fs::path& tmp)>& write_tmp) {
  std::error_code ignored;
  // A device or a pipe (/dev/stdout, /dev/full) is written in place: there is nothing to replace.
  if (fs::exists(path, ignored) && !fs::is_regular_file(path, ignored) && !fs::is_directory(path, ignored)) {
    write_tmp(path);
    return;
  }
  fs::path tmp = path;
  tmp += ".tmp";
  try {
    write_tmp(tmp);
    // On the disk before the rename: otherwise a power cut after it can leave PATH empty on file
    // systems that write data after metadata (XFS, btrfs), the old file gone with it.
    if (const int error = sync_path(tmp, O_RDONLY))
      throw AtomicWriteError("writing '" + tmp.string() + "' to the disk failed: " + std::strerror(error));
  } catch (...) {
    fs::remove(tmp, ignored);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (!ec) {
    // The rename itself is made durable by the folder's fsync; a folder that cannot be synced
    // (some network file systems) still holds the whole new file or the whole old one.
    sync_path(path.has_parent_path() ? path.parent_path() : fs::path("."), O_RDONLY | O_DIRECTORY);
    return;
  }
  fs::remove(tmp, ignored);
  throw AtomicWriteError("cannot replace '" + path.string() + "' with '" + tmp.string() + "': " + ec.message());
}

void write_file_atomically(const fs::path& path, std::string_view bytes) {
  replace_file_atomically(path, [&](const fs::path& tmp) {
    std::FILE* file = std::fopen(tmp.c_str(), "wb");
    if (!file)
      throw AtomicWriteError("cannot open '" + tmp.string() + "' for writing: " + std::strerror(errno));
    int error = 0;
    if (std::fwrite(bytes.data(), 1, bytes.size(), file) != bytes.size()) error = errno;
    // Closing flushes the buffer, so a full disk may only show here.
    if (std::fclose(file) != 0 && error == 0) error = errno;
    if (error) throw AtomicWriteError("writing '" + tmp.string() + "' failed: " + std::strerror(error));
  });
}

}  // namespace posefree
