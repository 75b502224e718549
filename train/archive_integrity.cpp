#include "train/archive_integrity.h"

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>

namespace posefree {
namespace {

// Little-endian fields of the zip format (PKWARE APPNOTE 6.3: end of central directory record,
// its zip64 form and locator, central directory headers, local file headers).
constexpr uint32_t kEndRecord = 0x06054b50, kZip64End = 0x06064b50, kZip64Locator = 0x07064b50,
                   kCentralHeader = 0x02014b50, kLocalHeader = 0x04034b50;

class Reader {
 public:
  Reader(const std::string& bytes, const std::filesystem::path& path) : bytes_(bytes), path_(path) {}

  uint64_t field(uint64_t at, int size) const {
    if (at > bytes_.size() || uint64_t(size) > bytes_.size() - at)
      fail("a record reaches past the end of the file (truncated?)");
    uint64_t v = 0;
    for (int i = size - 1; i >= 0; --i) v = (v << 8) | uint8_t(bytes_[at + uint64_t(i)]);
    return v;
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw ArchiveError("checkpoint " + path_.string() + " is damaged: " + what +
                       " (copy it again, or train again)");
  }

  size_t size() const { return bytes_.size(); }

 private:
  const std::string& bytes_;
  const std::filesystem::path& path_;
};

struct Directory {
  uint64_t entries = 0, offset = 0;
};

// The end record is the last 22 bytes but for a comment of at most 65,535 bytes.
Directory find_directory(const Reader& r) {
  if (r.size() < 22) r.fail("too short to be a zip archive");
  const uint64_t lowest = r.size() >= 22 + 65535 ? r.size() - 22 - 65535 : 0;
  for (uint64_t at = r.size() - 22;; --at) {
    if (r.field(at, 4) == kEndRecord && at + 22 + r.field(at + 20, 2) == r.size()) {
      Directory d{r.field(at + 10, 2), r.field(at + 16, 4)};
      if ((d.entries == 0xFFFF || d.offset == 0xFFFFFFFF) && at >= 20 &&
          r.field(at - 20, 4) == kZip64Locator) {
        const uint64_t end64 = r.field(at - 20 + 8, 8);
        if (r.field(end64, 4) != kZip64End) r.fail("its zip64 end record is missing");
        d = {r.field(end64 + 32, 8), r.field(end64 + 48, 8)};
      }
      return d;
    }
    if (at == lowest) r.fail("no zip end record (not a checkpoint, or truncated)");
  }
}

uLong crc_of_stored(const Bytef* data, uint64_t size) {
  uLong sum = crc32(0L, Z_NULL, 0);
  for (uint64_t done = 0; done < size;) {
    const uInt chunk = uInt(std::min<uint64_t>(size - done, 1u << 30));
    sum = crc32(sum, data + done, chunk);
    done += chunk;
  }
  return sum;
}

// Inflates a raw deflate stream a block at a time (nothing is kept), checking that it holds
// exactly `uncompressed` bytes, and returns their CRC-32.
uLong crc_of_deflated(const Bytef* data, uint64_t size, uint64_t uncompressed, const Reader& r,
                      const std::string& name) {
  z_stream z{};
  if (inflateInit2(&z, -MAX_WBITS) != Z_OK) r.fail("zlib cannot start inflating");
  z.next_in = const_cast<Bytef*>(data);
  z.avail_in = uInt(std::min<uint64_t>(size, 1u << 30));
  uLong sum = crc32(0L, Z_NULL, 0);
  uint64_t produced = 0;
  Bytef block[1 << 16];
  int status = Z_OK;
  while (status == Z_OK) {
    z.next_out = block;
    z.avail_out = sizeof block;
    status = inflate(&z, Z_NO_FLUSH);
    const uint64_t got = sizeof block - z.avail_out;
    produced += got;
    sum = crc32(sum, block, uInt(got));
    if (produced > uncompressed) break;  // more than the directory says: stop early
    if (status == Z_BUF_ERROR && z.avail_in == 0) break;
  }
  inflateEnd(&z);
  if (status != Z_STREAM_END || produced != uncompressed)
    r.fail("entry '" + name + "' does not inflate to its recorded size");
  return sum;
}

}  // namespace

void check_archive_integrity(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ArchiveError("cannot open checkpoint " + path.string());
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const Reader r(bytes, path);
  const Directory dir = find_directory(r);
  if (dir.entries == 0) r.fail("the archive holds no entries");
  uint64_t at = dir.offset;
  for (uint64_t k = 0; k < dir.entries; ++k) {
    if (r.field(at, 4) != kCentralHeader) r.fail("its central directory is broken");
    const uint64_t method = r.field(at + 10, 2), crc = r.field(at + 16, 4);
    uint64_t compressed = r.field(at + 20, 4), uncompressed = r.field(at + 24, 4);
    const uint64_t name_length = r.field(at + 28, 2), extra_length = r.field(at + 30, 2),
                   comment_length = r.field(at + 32, 2);
    uint64_t local = r.field(at + 42, 4);
    const std::string name = bytes.substr(at + 46, name_length).substr(0, 200);
    // Zip64: the fields set to 0xFFFFFFFF follow, 8 bytes each, in the extra field 0x0001.
    for (uint64_t e = at + 46 + name_length, end = e + extra_length; e + 4 <= end;) {
      const uint64_t id = r.field(e, 2), size = r.field(e + 2, 2);
      uint64_t v = e + 4;
      if (id == 0x0001) {
        if (uncompressed == 0xFFFFFFFF) uncompressed = r.field(v, 8), v += 8;
        if (compressed == 0xFFFFFFFF) compressed = r.field(v, 8), v += 8;
        if (local == 0xFFFFFFFF) local = r.field(v, 8);
      }
      e += 4 + size;
    }
    if (r.field(local, 4) != kLocalHeader) r.fail("entry '" + name + "' has no local header");
    const uint64_t data = local + 30 + r.field(local + 26, 2) + r.field(local + 28, 2);
    if (data > r.size() || compressed > r.size() - data)
      r.fail("entry '" + name + "' reaches past the end of the file (truncated?)");
    // Tensors are stored, TorchScript source deflated; the CRC-32 is of the uncompressed bytes.
    const auto* first = reinterpret_cast<const Bytef*>(bytes.data() + data);
    uLong sum = 0;
    if (method == 0) {
      if (compressed != uncompressed) r.fail("entry '" + name + "' has inconsistent sizes");
      sum = crc_of_stored(first, compressed);
    } else if (method == 8) {
      sum = crc_of_deflated(first, compressed, uncompressed, r, name);
    } else {
      r.fail("entry '" + name + "' uses compression method " + std::to_string(method) +
             ", which LibTorch does not write");
    }
    if (sum != crc) r.fail("entry '" + name + "' does not match its CRC-32");
    at += 46 + name_length + extra_length + comment_length;
  }
}

}  // namespace posefree
