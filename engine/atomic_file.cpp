#include "engine/atomic_file.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

namespace posefree {

namespace fs = std::filesystem;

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
  } catch (...) {
    fs::remove(tmp, ignored);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (!ec) return;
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
