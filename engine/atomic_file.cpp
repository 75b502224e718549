#include "engine/atomic_file.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

namespace posefree {

void write_file_atomically(const std::filesystem::path& path, std::string_view bytes) {
  namespace fs = std::filesystem;
  fs::path tmp = path;
  tmp += ".tmp";
  std::FILE* file = std::fopen(tmp.c_str(), "wb");
  if (!file)
    throw AtomicWriteError("cannot open '" + tmp.string() + "' for writing: " + std::strerror(errno));
  int error = 0;
  if (std::fwrite(bytes.data(), 1, bytes.size(), file) != bytes.size()) error = errno;
  // Closing flushes the buffer, so a full disk may only show here.
  if (std::fclose(file) != 0 && error == 0) error = errno;
  std::error_code ec;
  if (error == 0) fs::rename(tmp, path, ec);
  if (error == 0 && !ec) return;
  std::error_code ignored;
  fs::remove(tmp, ignored);
  throw AtomicWriteError(error ? "writing '" + tmp.string() + "' failed: " + std::strerror(error)
                               : "cannot replace '" + path.string() + "' with '" + tmp.string() + "': " + ec.message());
}

}  // namespace posefree
