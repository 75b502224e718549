#include "engine/image_io.h"

#include <gtest/gtest.h>

#include "tests/lmo_data.h"
#include "tests/scratch_dir.h"

#include <algorithm>
#include <fstream>
#include <string>
#include <unistd.h>

// The JPEG test needs a JPEG file; stb_image_write makes one. STATIC keeps its symbols private
// to this test so it cannot clash with any other copy linked into the engine.
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>

namespace posefree {
namespace {

namespace fs = std::filesystem;

// Each test gets a fresh directory, removed afterwards.
class ImageIoTest : public ::testing::Test {
 protected:
  fs::path file(const std::string& name) const { return dir_ / name; }

  testing::ScratchDir scratch_{"posefree_image_io"};
  const fs::path dir_ = scratch_.path();
};

// Odd sizes catch row-stride mistakes; the pattern covers 0 and 255 and differs per channel.
constexpr int kWidth = 37, kHeight = 19;

std::vector<uint8_t> pattern8(int width, int height, int channels) {
  std::vector<uint8_t> pixels(size_t(width) * height * channels);
  for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = uint8_t((i * 37 + i / 7) % 256);
  pixels.front() = 0;
  pixels.back() = 255;
  return pixels;
}

std::vector<uint16_t> pattern16(int width, int height) {
  std::vector<uint16_t> pixels(size_t(width) * height);
  for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = uint16_t(i * 1031 + 7);
  // Values that expose byte-order and truncation bugs.
  const uint16_t special[] = {0, 1, 255, 256, 1234, 0x0102, 0xFF00, 65535};
  std::copy_n(std::begin(special), std::min(std::size(special), pixels.size()), pixels.begin());
  return pixels;
}

void write_text(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

// Asserts that `call` throws ImageError whose message names `path` and contains `reason`.
template <class F>
void expect_image_error(F&& call, const fs::path& path, const std::string& reason) {
  try {
    call();
    ADD_FAILURE() << "no ImageError for " << path;
  } catch (const ImageError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << e.what();
  }
}

class RoundTrip8 : public ImageIoTest, public ::testing::WithParamInterface<int> {};

TEST_P(RoundTrip8, ReadImageReturnsWhatWritePngWrote) {
  const int channels = GetParam();
  const auto pixels = pattern8(kWidth, kHeight, channels);
  const auto path = file("img.png");
  write_png(path, pixels, kWidth, kHeight, channels);
  const Image8 image = read_image(path);
  EXPECT_EQ(image.width, kWidth);
  EXPECT_EQ(image.height, kHeight);
  EXPECT_EQ(image.channels, channels);
  EXPECT_EQ(image.pixels, pixels);
}

INSTANTIATE_TEST_SUITE_P(Channels, RoundTrip8, ::testing::Values(1, 2, 3, 4));

TEST_F(ImageIoTest, Png16RoundTripKeepsValuesAbove255) {
  const auto pixels = pattern16(kWidth, kHeight);
  const auto path = file("depth.png");
  write_png16(path, pixels, kWidth, kHeight);
  int width = 0, height = 0;
  EXPECT_EQ(read_png16(path, width, height), pixels);
  EXPECT_EQ(width, kWidth);
  EXPECT_EQ(height, kHeight);
}

// stb_image is an independent decoder: it reduces 16-bit samples to their high byte, so it
// sees the file's big-endian layout the way any other reader (BOP's toolkit) would.
TEST_F(ImageIoTest, Png16FileIsBigEndianForOtherReaders) {
  const std::vector<uint16_t> pixels = {0x0102, 0xFF00, 0x00FF, 65535};
  const auto path = file("depth.png");
  write_png16(path, pixels, 2, 2);
  const Image8 image = read_image(path);
  ASSERT_EQ(image.channels, 1);
  EXPECT_EQ(image.pixels, (std::vector<uint8_t>{0x01, 0xFF, 0x00, 0xFF}));
}

TEST_F(ImageIoTest, ReadPng16WidensEightBitGrayWithoutScaling) {
  const auto pixels = pattern8(kWidth, kHeight, 1);
  const auto path = file("mask.png");
  write_png(path, pixels, kWidth, kHeight, 1);
  int width = 0, height = 0;
  const auto wide = read_png16(path, width, height);
  EXPECT_EQ(wide, std::vector<uint16_t>(pixels.begin(), pixels.end()));
}

TEST_F(ImageIoTest, ReadPng16RejectsColourPng) {
  const auto path = file("rgb.png");
  write_png(path, pattern8(4, 4, 3), 4, 4, 3);
  int width = 0, height = 0;
  expect_image_error([&] { read_png16(path, width, height); }, path, "expected a grayscale PNG, got RGB 8-bit");
}

TEST_F(ImageIoTest, ReadImageConvertsChannels) {
  const auto rgb = pattern8(kWidth, kHeight, 3);
  const auto path = file("rgb.png");
  write_png(path, rgb, kWidth, kHeight, 3);
  const size_t n = size_t(kWidth) * kHeight;

  const Image8 gray = read_image(path, 1);
  ASSERT_EQ(gray.channels, 1);
  ASSERT_EQ(gray.pixels.size(), n);
  for (size_t i = 0; i < n; ++i)  // stb_image's luma: (77 R + 150 G + 29 B) / 256
    ASSERT_EQ(gray.pixels[i], (77 * rgb[3 * i] + 150 * rgb[3 * i + 1] + 29 * rgb[3 * i + 2]) >> 8) << i;

  const Image8 rgba = read_image(path, 4);
  ASSERT_EQ(rgba.channels, 4);
  ASSERT_EQ(rgba.pixels.size(), 4 * n);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) ASSERT_EQ(rgba.pixels[4 * i + c], rgb[3 * i + c]) << i;
    ASSERT_EQ(rgba.pixels[4 * i + 3], 255) << i;
  }
}

TEST_F(ImageIoTest, ReadImageExpandsGrayAndDropsAlpha) {
  const auto gray = pattern8(kWidth, kHeight, 1);
  write_png(file("gray.png"), gray, kWidth, kHeight, 1);
  const Image8 rgb = read_image(file("gray.png"), 3);
  ASSERT_EQ(rgb.pixels.size(), 3 * gray.size());
  for (size_t i = 0; i < gray.size(); ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(rgb.pixels[3 * i + c], gray[i]) << i;

  const auto rgba = pattern8(kWidth, kHeight, 4);
  write_png(file("rgba.png"), rgba, kWidth, kHeight, 4);
  const Image8 no_alpha = read_image(file("rgba.png"), 3);
  ASSERT_EQ(no_alpha.pixels.size(), 3 * gray.size());
  for (size_t i = 0; i < gray.size(); ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(no_alpha.pixels[3 * i + c], rgba[4 * i + c]) << i;
}

// JPEG is lossy, so a flat colour is compared within a small tolerance.
TEST_F(ImageIoTest, ReadImageDecodesJpeg) {
  const uint8_t colour[3] = {200, 90, 30};
  std::vector<uint8_t> pixels;
  for (int i = 0; i < 16 * 16; ++i) pixels.insert(pixels.end(), colour, colour + 3);
  const auto path = file("flat.jpg");
  ASSERT_TRUE(stbi_write_jpg(path.c_str(), 16, 16, 3, pixels.data(), 100));
  const Image8 image = read_image(path);
  EXPECT_EQ(image.width, 16);
  EXPECT_EQ(image.height, 16);
  ASSERT_EQ(image.channels, 3);
  for (size_t i = 0; i < image.pixels.size(); ++i) ASSERT_NEAR(image.pixels[i], colour[i % 3], 3) << i;
}

TEST_F(ImageIoTest, ReadsRealLmoFrame) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const fs::path frame = testing::lmo_dir() / "test/000002/rgb/000003.png";
  const Image8 image = read_image(frame);
  EXPECT_EQ(image.width, 640);
  EXPECT_EQ(image.height, 480);
  EXPECT_EQ(image.channels, 3);
}

TEST_F(ImageIoTest, MissingFileThrows) {
  const auto path = file("absent.png");
  int width = 0, height = 0;
  expect_image_error([&] { read_image(path); }, path, "No such file");
  expect_image_error([&] { read_png16(path, width, height); }, path, "No such file");
}

TEST_F(ImageIoTest, GarbageFileThrows) {
  const auto path = file("garbage.png");
  write_text(path, "this is not an image, just some text long enough to look at\n");
  int width = 0, height = 0;
  expect_image_error([&] { read_image(path); }, path, "cannot decode image");
  expect_image_error([&] { read_png16(path, width, height); }, path, "not a PNG file");
}

// A truncated file fails inside libpng's row decoding: the longjmp error path.
// stb_image would also decode TGA, BMP, PSD and more; posefree reads PNG and JPEG only, and
// refuses the rest by their first bytes (a 47-byte "TGA" once took a minute to decode).
TEST_F(ImageIoTest, OnlyPngAndJpegAreRead) {
  const auto path = file("image.tga");
  const unsigned char tga[] = {0x3a, 0x00, 0x0a, 0x49, 0x1d, 0, 0, 0, 0, 0, 0, 0, 0x00, 0x18, 0x18, 0x18, 0x18, 0x18};
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(tga), sizeof tga);
  expect_image_error([&] { read_image(path); }, path, "not a PNG or JPEG file");
}

// stb_image's JPEG decoder wrote past its 257-entry table on Huffman tables of more than 256
// codes (found by fuzzing: tests/fuzz/regressions/fuzz_png); read_image refuses them first.
TEST_F(ImageIoTest, CorruptJpegHuffmanTablesAreRefusedBeforeDecoding) {
  const auto write = [&](const std::string& name, const std::string& bytes) {
    const auto path = file(name);
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  };
  // SOI, then a DHT segment of one table whose counts add up to 16 x 20 = 320 codes.
  std::string dht = std::string("\xFF\xD8\xFF\xC4", 4);
  const size_t length = 2 + 17 + 320;
  dht += char(length >> 8), dht += char(length & 0xFF), dht += char(0x00);
  dht += std::string(16, char(20)) + std::string(320, char(1)) + std::string("\xFF\xD9", 2);
  const auto many = write("many.jpg", dht);
  expect_image_error([&] { read_image(many); }, many, "declares 320 codes (at most 256)");
  // The 19-byte input the fuzzer found: a DHT segment longer than the file.
  const auto cut = write("cut.jpg", std::string("\xFF\xD8\xFF\xFF\xFF\xFF\xFF\xFF\xFF\xFF\xFF\xFF\xC4\x00\xFB\x00\x00\x43\xFF", 19));
  expect_image_error([&] { read_image(cut); }, cut, "runs past the end of the file");
}

TEST_F(ImageIoTest, TruncatedPngThrows) {
  const auto path = file("cut.png");
  write_png16(path, pattern16(kWidth, kHeight), kWidth, kHeight);
  fs::resize_file(path, fs::file_size(path) / 2);
  int width = 0, height = 0;
  expect_image_error([&] { read_png16(path, width, height); }, path, "PNG read failed");
  expect_image_error([&] { read_image(path); }, path, "cannot decode image");
}

TEST_F(ImageIoTest, UnwritablePathThrows) {
  const auto path = file("no_such_dir/out.png");
  expect_image_error([&] { write_png(path, pattern8(2, 2, 1), 2, 2, 1); }, path, "cannot open for writing");
  expect_image_error([&] { write_png16(path, pattern16(2, 2), 2, 2); }, path, "cannot open for writing");
}

// /dev/full accepts open and fails every write: small files fail when closed, large ones
// inside libpng's buffered writes.
TEST_F(ImageIoTest, FullDiskThrows) {
  const fs::path full = "/dev/full";
  if (!fs::exists(full)) GTEST_SKIP() << "no /dev/full";
  expect_image_error([&] { write_png(full, pattern8(2, 2, 1), 2, 2, 1); }, full, "write failed");
  const int big = 512;
  std::vector<uint8_t> noise(size_t(big) * big * 3);
  for (size_t i = 0; i < noise.size(); ++i) noise[i] = uint8_t(i * 2654435761u >> 13);
  expect_image_error([&] { write_png(full, noise, big, big, 3); }, full, "write failed");
}

// Images are written to PATH.tmp and renamed (engine/atomic_file.h): an existing image is
// replaced whole, no temporary is left, and a refused write leaves the old image as it was.
TEST_F(ImageIoTest, WritePngReplacesAnImageWholeAndLeavesNoTemporary) {
  const auto path = file("replaced.png");
  write_png(path, pattern8(4, 3, 1), 4, 3, 1);
  std::vector<uint8_t> other = pattern8(4, 3, 1);
  for (uint8_t& v : other) v = uint8_t(255 - v);
  write_png(path, other, 4, 3, 1);
  EXPECT_EQ(read_image(path, 1).pixels, other);
  EXPECT_FALSE(fs::exists(path.string() + ".tmp"));
  expect_image_error([&] { write_png(path, pattern8(2, 2, 1), 2, 3, 1); }, path, "expected 6");
  EXPECT_EQ(read_image(path, 1).pixels, other);
}

TEST_F(ImageIoTest, BadArgumentsThrow) {
  const auto path = file("bad.png");
  expect_image_error([&] { write_png(path, pattern8(2, 2, 3), 2, 3, 3); }, path, "expected 18");
  expect_image_error([&] { write_png(path, pattern8(2, 2, 5), 2, 2, 5); }, path, "5-channel");
  expect_image_error([&] { write_png16(path, {}, 0, 0); }, path, "0x0");
  write_png(path, pattern8(2, 2, 1), 2, 2, 1);
  expect_image_error([&] { read_image(path, 5); }, path, "want_channels");
}

}  // namespace
}  // namespace posefree
