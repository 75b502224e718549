#include "engine/image_io.h"

#include <png.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

// stb_image decodes read_image's JPEG files and mesh textures (PNG, JPEG, TGA, BMP, PNM, ...);
// read_image's PNG files go through libpng (fuzzing found undefined behaviour in stb_image's
// PNG path; docs/reliability.md). This is the one translation unit in the project that holds
// stb_image's implementation.
#define STB_IMAGE_IMPLEMENTATION
#define STBI_FAILURE_USERMSG
#include <stb/stb_image.h>

#include "engine/atomic_file.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

// Bulk writers (the render CLI) care more about speed than a few percent of file size: zlib
// level 2 with one fixed filter skips libpng's per-row trial of all five filters. SUB suits
// the smooth gradients of depth maps and renders and leaves flat mask areas as zero runs.
constexpr int kZlibLevel = 2;
constexpr int kPngFilter = PNG_FILTER_SUB;

[[noreturn]] void fail(const fs::path& path, const std::string& reason) {
  throw ImageError(path.string() + ": " + reason);
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

File open_file(const fs::path& path, const char* mode, const char* purpose) {
  File file(std::fopen(path.c_str(), mode));
  if (!file) fail(path, std::string("cannot open for ") + purpose + ": " + std::strerror(errno));
  return file;
}

// Closing is where buffered writes reach the disk, so its failure (disk full) is a write error.
void close_written_file(File file, const fs::path& path) {
  if (std::fclose(file.release()) != 0) fail(path, std::string("write failed: ") + std::strerror(errno));
}

// libpng reports errors through a callback that must not return. It records the message here
// and longjmps back to the setjmp of the libpng-calling function, which returns false; the
// caller then throws. Functions that call setjmp keep only trivially destructible locals,
// because longjmp skips destructors.
struct PngError {
  char message[200] = "out of memory";  // what a failed png_create_*_struct means
};

[[noreturn]] void on_png_error(png_structp png, png_const_charp message) {
  auto* error = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(error->message, sizeof error->message, "%s", message);
  png_longjmp(png, 1);
}

// Warnings (e.g. about an unusual colour profile) do not affect the pixels we return.
void on_png_warning(png_structp, png_const_charp) {}

// What encode_png writes: `height` rows of `row_bytes` bytes each, packed, starting at `data`.
struct PngLayout {
  const uint8_t* data;
  int width, height, bit_depth, color_type;
  size_t row_bytes;
};

bool encode_png(std::FILE* file, const PngLayout& layout, PngError& error) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, on_png_error, on_png_warning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, file);
  png_set_compression_level(png, kZlibLevel);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, kPngFilter);
  png_set_IHDR(png, info, layout.width, layout.height, layout.bit_depth, layout.color_type,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_BASE, PNG_FILTER_TYPE_BASE);
  png_write_info(png, info);
  // PNG stores 16-bit samples big-endian; libpng swaps its own copy of each row, not ours.
  if (layout.bit_depth == 16 && std::endian::native == std::endian::little) png_set_swap(png);
  // Rows go straight from the caller's buffer: no row-pointer array, no per-row copies of ours.
  for (int y = 0; y < layout.height; ++y) png_write_row(png, layout.data + size_t(y) * layout.row_bytes);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

// Throws unless `given` samples exactly fill a width x height image of `per_pixel` samples each.
void check_buffer(const fs::path& path, int width, int height, int per_pixel, size_t given) {
  if (width <= 0 || height <= 0)
    fail(path, "cannot write a " + std::to_string(width) + "x" + std::to_string(height) + " image");
  const size_t expected = size_t(width) * size_t(height) * size_t(per_pixel);
  if (given != expected)
    fail(path, "pixel buffer holds " + std::to_string(given) + " samples, expected " +
                   std::to_string(expected));
}

// Written whole to PATH.tmp and renamed, so an interrupted run never leaves half an image.
void write_png_file(const fs::path& path, const PngLayout& layout) {
  try {
    replace_file_atomically(path, [&](const fs::path& tmp) {
      File file = open_file(tmp, "wb", "writing");
      PngError error;
      if (!encode_png(file.get(), layout, error)) fail(tmp, std::string("PNG write failed: ") + error.message);
      close_written_file(std::move(file), tmp);
    });
  } catch (const AtomicWriteError& e) {
    fail(path, e.what());
  }
}

// Owns a libpng read struct for one file; the destructor frees it on every path.
class PngReader {
 public:
  PngReader(std::FILE* file, PngError& error)
      : png_(png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, on_png_error, on_png_warning)),
        info_(png_ ? png_create_info_struct(png_) : nullptr) {
    if (info_) png_init_io(png_, file);
  }
  ~PngReader() { png_destroy_read_struct(&png_, &info_, nullptr); }
  PngReader(const PngReader&) = delete;
  PngReader& operator=(const PngReader&) = delete;

  // How samples come out; 16-bit ones always in host byte order. `Stored`: samples below 8 bits
  // unpack to one byte each with their stored values (not rescaled). `Expanded`, as stb_image
  // decodes: palettes expand to RGB, a tRNS chunk to an alpha channel, gray below 8 bits scales
  // to 0-255.
  enum class Samples { Stored, Expanded };

  // Reads the header and sets up the output. Returns false on a libpng error; `too_large` is
  // set (and nothing decoded) for an image over kMaxImagePixels.
  bool read_header(Samples samples) {
    if (!info_) return false;
    if (setjmp(png_jmpbuf(png_))) return false;
    png_read_info(png_, info_);
    width = int(png_get_image_width(png_, info_));
    height = int(png_get_image_height(png_, info_));
    bit_depth = png_get_bit_depth(png_, info_);
    color_type = png_get_color_type(png_, info_);
    too_large = int64_t(width) * int64_t(height) > kMaxImagePixels;
    if (too_large) return true;
    if (samples == Samples::Stored) {
      if (bit_depth < 8) png_set_packing(png_);
    } else {
      if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png_);
      if (png_get_valid(png_, info_, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png_);
      if (color_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png_);
    }
    if (bit_depth == 16 && std::endian::native == std::endian::little) png_set_swap(png_);
    passes = png_set_interlace_handling(png_);
    png_read_update_info(png_, info_);
    row_bytes = png_get_rowbytes(png_, info_);
    channels = png_get_channels(png_, info_);
    return true;
  }

  // Decodes every row into `data` (height x row_bytes). Interlaced files take several passes
  // over the same rows, each filling in more pixels.
  bool read_rows(uint8_t* data) {
    if (setjmp(png_jmpbuf(png_))) return false;
    for (int pass = 0; pass < passes; ++pass)
      for (int y = 0; y < height; ++y) png_read_row(png_, data + size_t(y) * row_bytes, nullptr);
    png_read_end(png_, nullptr);
    return true;
  }

  int width = 0, height = 0, bit_depth = 0, color_type = 0, passes = 1, channels = 0;
  bool too_large = false;
  size_t row_bytes = 0;

 private:
  png_structp png_;
  png_infop info_;
};

std::string describe_format(int color_type, int bit_depth) {
  const char* name = color_type == PNG_COLOR_TYPE_GRAY         ? "gray"
                     : color_type == PNG_COLOR_TYPE_GRAY_ALPHA ? "gray+alpha"
                     : color_type == PNG_COLOR_TYPE_RGB        ? "RGB"
                     : color_type == PNG_COLOR_TYPE_RGB_ALPHA  ? "RGBA"
                     : color_type == PNG_COLOR_TYPE_PALETTE    ? "palette"
                                                               : "unknown colour type";
  return std::string(name) + " " + std::to_string(bit_depth) + "-bit";
}

bool has_png_signature(std::FILE* file) {
  png_byte signature[8];
  if (std::fread(signature, 1, sizeof signature, file) != sizeof signature) return false;
  std::rewind(file);
  return png_sig_cmp(signature, 0, sizeof signature) == 0;
}

int png_color_type(int channels) {
  switch (channels) {
    case 1: return PNG_COLOR_TYPE_GRAY;
    case 2: return PNG_COLOR_TYPE_GRAY_ALPHA;
    case 3: return PNG_COLOR_TYPE_RGB;
    case 4: return PNG_COLOR_TYPE_RGB_ALPHA;
    default: return -1;
  }
}

std::string too_large_message(int width, int height) {
  return "cannot decode image: " + std::to_string(width) + "x" + std::to_string(height) +
         " is larger than posefree reads (" + std::to_string(kMaxImagePixels) + " pixels at most)";
}

// Converts interleaved 8- or 16-bit samples from `from` to `to` channels as stb_image's
// stbi__convert_format(16) does, so that PNG and JPEG files convert alike: gray replicates,
// colour to gray takes stb's luma, a missing alpha is the maximum.
template <typename T>
std::vector<T> convert_channels(const std::vector<T>& in, int from, int to) {
  if (from == to || to == 0) return in;
  const size_t pixels = in.size() / size_t(from);
  std::vector<T> out(pixels * size_t(to));
  for (size_t i = 0; i < pixels; ++i) {
    const T* p = &in[i * size_t(from)];
    T* q = &out[i * size_t(to)];
    const bool colour = from >= 3;
    const T gray = colour ? T((int(p[0]) * 77 + int(p[1]) * 150 + int(p[2]) * 29) >> 8) : p[0];
    const T alpha = from == 2 ? p[1] : from == 4 ? p[3] : std::numeric_limits<T>::max();
    if (to <= 2) {
      q[0] = gray;
    } else {
      for (int c = 0; c < 3; ++c) q[c] = colour ? p[c] : gray;
    }
    if (to == 2) q[1] = alpha;
    if (to == 4) q[3] = alpha;
  }
  return out;
}

// read_image's PNG path. Like stb_image, 16-bit files convert their channels at 16 bits and
// then keep each sample's high byte.
Image8 read_png8(std::FILE* file, const fs::path& path, int want_channels) {
  PngError error;
  PngReader reader(file, error);
  if (!reader.read_header(PngReader::Samples::Expanded))
    fail(path, std::string("cannot decode image: ") + error.message);
  if (reader.too_large) fail(path, too_large_message(reader.width, reader.height));
  Image8 image{reader.width, reader.height, want_channels ? want_channels : reader.channels, {}};
  const size_t samples = size_t(reader.width) * size_t(reader.height) * size_t(reader.channels);
  if (reader.bit_depth == 16) {
    std::vector<uint16_t> wide(samples);
    if (!reader.read_rows(reinterpret_cast<uint8_t*>(wide.data())))
      fail(path, std::string("cannot decode image: ") + error.message);
    wide = convert_channels(wide, reader.channels, want_channels);
    image.pixels.resize(wide.size());
    std::transform(wide.begin(), wide.end(), image.pixels.begin(), [](uint16_t v) { return uint8_t(v >> 8); });
  } else {
    image.pixels.resize(samples);
    if (!reader.read_rows(image.pixels.data()))
      fail(path, std::string("cannot decode image: ") + error.message);
    image.pixels = convert_channels(image.pixels, reader.channels, want_channels);
  }
  return image;
}

// stb_image's JPEG decoder writes past its 257-entry code-size table when a Huffman table
// declares more than 256 codes (found by fuzzing: docs/reliability.md). Such a table is corrupt
// (JPEG's limit is 256 symbols), so the segments are checked before stb_image sees the file.
void check_jpeg_huffman_tables(const std::string& bytes, const fs::path& path) {
  const auto at = [&](size_t i) { return i < bytes.size() ? uint8_t(bytes[i]) : uint8_t(0); };
  size_t i = 2;  // after SOI
  while (i + 4 <= bytes.size()) {
    if (at(i) != 0xFF) {  // entropy-coded data after a scan: find the next marker
      ++i;
      continue;
    }
    const uint8_t marker = at(i + 1);
    if (marker == 0xFF || marker == 0x00 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
      ++i;  // fill byte, stuffed zero, restart marker or TEM: no length
      continue;
    }
    if (marker == 0xD9) return;  // EOI
    const size_t length = size_t(at(i + 2)) << 8 | at(i + 3);
    if (length < 2) fail(path, "cannot decode image: a JPEG segment with length " + std::to_string(length));
    if (marker == 0xC4) {  // DHT: tables of 1 + 16 count bytes and their symbols
      if (i + 2 + length > bytes.size())
        fail(path, "cannot decode image: a JPEG Huffman table segment runs past the end of the file");
      const size_t end = i + 2 + length;
      for (size_t t = i + 4; t < end;) {
        size_t codes = 0;
        for (size_t k = 1; k <= 16; ++k) codes += at(t + k);
        if (codes > 256)
          fail(path, "cannot decode image: a JPEG Huffman table declares " + std::to_string(codes) +
                         " codes (at most 256): the file is corrupt");
        t += 17 + codes;
      }
    }
    i += 2 + length;
  }
}

}  // namespace

Image8 read_image(const fs::path& path, int want_channels) {
  if (want_channels < 0 || want_channels > 4)
    fail(path, "want_channels must be 0..4, got " + std::to_string(want_channels));
  File file = open_file(path, "rb", "reading");
  // Only PNG and JPEG: stb_image also decodes TGA, PSD, PIC and more, whose headers need no
  // magic and may declare huge images that a few bytes "fill" (a 47-byte file once decoded as a
  // 6144x6168 RLE TGA for a minute; docs/reliability.md).
  unsigned char magic[8] = {};
  const size_t got = std::fread(magic, 1, sizeof magic, file.get());
  const bool png = got == 8 && std::memcmp(magic, "\x89PNG\r\n\x1a\n", 8) == 0;
  const bool jpeg = got >= 3 && magic[0] == 0xFF && magic[1] == 0xD8 && magic[2] == 0xFF;
  if (!png && !jpeg) fail(path, "cannot decode image: not a PNG or JPEG file");
  std::rewind(file.get());
  if (png) return read_png8(file.get(), path, want_channels);
  std::string bytes;
  for (char buffer[1 << 16]; const size_t n = std::fread(buffer, 1, sizeof buffer, file.get());)
    bytes.append(buffer, n);
  check_jpeg_huffman_tables(bytes, path);
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int size_in = int(std::min<size_t>(bytes.size(), size_t(std::numeric_limits<int>::max())));
  int width = 0, height = 0, file_channels = 0;
  if (stbi_info_from_memory(data, size_in, &width, &height, &file_channels) &&
      int64_t(width) * int64_t(height) > kMaxImagePixels)
    fail(path, too_large_message(width, height));
  std::unique_ptr<stbi_uc, void (*)(void*)> decoded(
      stbi_load_from_memory(data, size_in, &width, &height, &file_channels, want_channels), stbi_image_free);
  if (!decoded) fail(path, std::string("cannot decode image: ") + stbi_failure_reason());
  Image8 image{width, height, want_channels ? want_channels : file_channels, {}};
  const size_t size = size_t(width) * size_t(height) * size_t(image.channels);
  image.pixels.assign(decoded.get(), decoded.get() + size);
  return image;
}

void write_png(const fs::path& path, std::span<const uint8_t> pixels, int width, int height,
               int channels) {
  const int color_type = png_color_type(channels);
  if (color_type < 0) fail(path, "cannot write a " + std::to_string(channels) + "-channel PNG (1 to 4)");
  check_buffer(path, width, height, channels, pixels.size());
  write_png_file(path, {pixels.data(), width, height, 8, color_type, size_t(width) * size_t(channels)});
}

void write_png16(const fs::path& path, std::span<const uint16_t> pixels, int width, int height) {
  check_buffer(path, width, height, 1, pixels.size());
  write_png_file(path, {reinterpret_cast<const uint8_t*>(pixels.data()), width, height, 16,
                        PNG_COLOR_TYPE_GRAY, size_t(width) * sizeof(uint16_t)});
}

std::vector<uint16_t> read_png16(const fs::path& path, int& width, int& height) {
  File file = open_file(path, "rb", "reading");
  if (!has_png_signature(file.get())) fail(path, "not a PNG file");
  PngError error;
  PngReader reader(file.get(), error);
  if (!reader.read_header(PngReader::Samples::Stored))
    fail(path, std::string("PNG read failed: ") + error.message);
  if (reader.too_large) fail(path, too_large_message(reader.width, reader.height));
  if (reader.color_type != PNG_COLOR_TYPE_GRAY)
    fail(path, "expected a grayscale PNG, got " + describe_format(reader.color_type, reader.bit_depth));

  const size_t count = size_t(reader.width) * size_t(reader.height);
  std::vector<uint16_t> pixels(count);
  if (reader.bit_depth == 16) {
    if (!reader.read_rows(reinterpret_cast<uint8_t*>(pixels.data())))
      fail(path, std::string("PNG read failed: ") + error.message);
  } else {
    // libpng can only widen samples by rescaling (8-bit v to v * 257); we keep stored values.
    std::vector<uint8_t> narrow(count);
    if (!reader.read_rows(narrow.data())) fail(path, std::string("PNG read failed: ") + error.message);
    std::copy(narrow.begin(), narrow.end(), pixels.begin());
  }
  width = reader.width;
  height = reader.height;
  return pixels;
}

}  // namespace posefree
