// PNG reading and writing for masks, depth maps, colour images and charts.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <vector>

namespace posefree {

struct ImageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// An 8-bit image, row-major, `channels` interleaved (1 gray, 3 RGB, 4 RGBA).
struct Image8 {
  int width = 0, height = 0, channels = 0;
  std::vector<uint8_t> pixels;
};

// The largest image read_image accepts: 2^27 pixels (e.g. 16384 x 8192; a 4K frame is 8.3M).
inline constexpr int64_t kMaxImagePixels = int64_t(1) << 27;

// Reads a PNG or JPEG; `want_channels` 0 keeps the file's channel count. Throws ImageError.
Image8 read_image(const std::filesystem::path& path, int want_channels = 0);

// Writes an 8-bit PNG (1, 3 or 4 channels). Throws ImageError naming the file on failure.
void write_png(const std::filesystem::path& path, std::span<const uint8_t> pixels, int width,
               int height, int channels);

// Writes a 16-bit grayscale PNG (values as given, e.g. depth in mm as BOP stores it).
void write_png16(const std::filesystem::path& path, std::span<const uint16_t> pixels, int width,
                 int height);

// Reads a 16-bit (or 8-bit, widened) grayscale PNG. Throws ImageError.
std::vector<uint16_t> read_png16(const std::filesystem::path& path, int& width, int& height);

}  // namespace posefree
