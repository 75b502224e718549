#include "tools/overlay.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>
#include <vector>

namespace posefree {
namespace {

// Odd sizes catch row/column mix-ups.
constexpr int kW = 13, kH = 9;

std::vector<uint8_t> rectangle(int x0, int y0, int x1, int y1, int w = kW, int h = kH) {
  std::vector<uint8_t> mask(size_t(w) * h, 0);
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) mask[size_t(y) * w + x] = 255;
  return mask;
}

uint8_t at(const std::vector<uint8_t>& mask, int x, int y, int w = kW) { return mask[size_t(y) * w + x]; }

// An RGB image whose every byte differs, so that any stray write shows.
Image8 pattern(int w = kW, int h = kH) {
  Image8 im{w, h, 3, std::vector<uint8_t>(size_t(w) * h * 3)};
  for (size_t i = 0; i < im.pixels.size(); ++i) im.pixels[i] = uint8_t(i * 7 % 251);
  return im;
}

Image8 constant(int w, int h, Rgb c) {
  Image8 im{w, h, 3, std::vector<uint8_t>(size_t(w) * h * 3)};
  for (size_t i = 0; i < im.pixels.size(); i += 3) {
    im.pixels[i] = c.r;
    im.pixels[i + 1] = c.g;
    im.pixels[i + 2] = c.b;
  }
  return im;
}

TEST(MaskContour, FilledRectangleGivesItsOnePixelBorder) {
  const auto contour = mask_contour(rectangle(3, 2, 9, 6), kW, kH);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const bool in = x >= 3 && x <= 9 && y >= 2 && y <= 6;
      const bool border = in && (x == 3 || x == 9 || y == 2 || y == 6);
      EXPECT_EQ(at(contour, x, y), border ? 255 : 0) << x << "," << y;
    }
}

TEST(MaskContour, EmptyMaskHasNoContour) {
  const auto contour = mask_contour(std::vector<uint8_t>(kW * kH, 0), kW, kH);
  EXPECT_EQ(std::count(contour.begin(), contour.end(), 0), kW * kH);
}

TEST(MaskContour, PixelsOnTheImageBorderAreOnTheContour) {
  // A full mask has no outside neighbour anywhere: only the image border bounds it.
  const auto full = mask_contour(std::vector<uint8_t>(kW * kH, 1), kW, kH);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      EXPECT_EQ(at(full, x, y), (x == 0 || y == 0 || x == kW - 1 || y == kH - 1) ? 255 : 0) << x << "," << y;
  // A rectangle cut by the left and top edges.
  const auto cut = mask_contour(rectangle(0, 0, 4, 3), kW, kH);
  EXPECT_EQ(at(cut, 0, 2), 255);
  EXPECT_EQ(at(cut, 2, 0), 255);
  EXPECT_EQ(at(cut, 4, 2), 255);
  EXPECT_EQ(at(cut, 2, 3), 255);
  EXPECT_EQ(at(cut, 2, 2), 0);
  EXPECT_EQ(at(cut, 5, 2), 0);
}

TEST(Dilate, IsTheChebyshevNeighbourhood) {
  std::vector<uint8_t> dot(kW * kH, 0);
  dot[size_t(4) * kW + 6] = 1;
  for (int r : {0, 1, 2, 5}) {
    const auto d = dilate(dot, kW, kH, r);
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        EXPECT_EQ(at(d, x, y), (std::abs(x - 6) <= r && std::abs(y - 4) <= r) ? 255 : 0)
            << "r " << r << " at " << x << "," << y;
  }
}

TEST(DrawContour, ThicknessTwoColoursTheContourDilatedByOnePixel) {
  const auto mask = rectangle(3, 2, 9, 6);
  const Image8 before = pattern();
  Image8 image = before;
  const Rgb green{0, 255, 0};
  draw_contour(image, mask, green, 2);
  // The contour is the rectangle's outline x in {3, 9} or y in {2, 6}; dilated by one pixel in
  // the 8-neighbourhood it is the ring between the rectangles [2, 10]x[1, 7] and [5, 7]x[4, 4].
  int coloured = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const bool outer = x >= 2 && x <= 10 && y >= 1 && y <= 7;
      const bool inner = x >= 5 && x <= 7 && y == 4;
      const size_t i = (size_t(y) * kW + x) * 3;
      if (outer && !inner) {
        ++coloured;
        EXPECT_EQ(image.pixels[i], 0);
        EXPECT_EQ(image.pixels[i + 1], 255);
        EXPECT_EQ(image.pixels[i + 2], 0);
      } else {
        for (int k = 0; k < 3; ++k) EXPECT_EQ(image.pixels[i + k], before.pixels[i + k]) << x << "," << y;
      }
    }
  EXPECT_EQ(coloured, 9 * 7 - 3);
}

TEST(DrawContour, ThicknessOneColoursTheContourOnly) {
  const auto mask = rectangle(3, 2, 9, 6);
  const auto contour = mask_contour(mask, kW, kH);
  const Image8 before = pattern();
  Image8 image = before;
  draw_contour(image, mask, {1, 2, 3}, 1);
  for (size_t p = 0; p < contour.size(); ++p)
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(image.pixels[3 * p + k], contour[p] ? uint8_t(k + 1) : before.pixels[3 * p + k]);
}

TEST(TintMask, BlendsByTheDocumentedFormula) {
  Image8 image = constant(kW, kH, {100, 101, 0});
  auto mask = rectangle(0, 0, 0, 0);
  tint_mask(image, mask, {255, 0, 10}, 0.4);
  // 0.6 * 100 + 0.4 * 255 = 162; 0.6 * 101 + 0 = 60.6 -> 61; 0 + 0.4 * 10 = 4.
  EXPECT_EQ(image.pixels[0], 162);
  EXPECT_EQ(image.pixels[1], 61);
  EXPECT_EQ(image.pixels[2], 4);
  // Outside the mask nothing changes.
  EXPECT_EQ(image.pixels[3], 100);
  EXPECT_EQ(image.pixels[4], 101);
  EXPECT_EQ(image.pixels[5], 0);
}

TEST(ResizeToWidth, KeepsAspectAndConstants) {
  const Image8 image = constant(640, 480, {12, 200, 77});
  const Image8 small = resize_to_width(image, 320);
  EXPECT_EQ(small.width, 320);
  EXPECT_EQ(small.height, 240);
  EXPECT_EQ(small.channels, 3);
  for (size_t i = 0; i < small.pixels.size(); i += 3) {
    ASSERT_EQ(small.pixels[i], 12);
    ASSERT_EQ(small.pixels[i + 1], 200);
    ASSERT_EQ(small.pixels[i + 2], 77);
  }
  // A factor that is not an integer: 640x480 to 100 wide is 100x75, still constant.
  const Image8 odd = resize_to_width(image, 100);
  EXPECT_EQ(odd.height, 75);
  EXPECT_EQ(odd.pixels[(size_t(74) * 100 + 99) * 3 + 1], 200);
  // Upscaling works too, rounding the height: 13x9 to 20 is 20x14 (13.85).
  EXPECT_EQ(resize_to_width(constant(kW, kH, {1, 2, 3}), 20).height, 14);
}

TEST(ResizeToWidth, AveragesBoxes) {
  // 4x2 gray -> 2x1: each output pixel is the mean of a 2x2 block.
  const Image8 image{4, 2, 1, {0, 100, 10, 20, 200, 100, 30, 40}};
  const Image8 small = resize_to_width(image, 2);
  ASSERT_EQ(small.height, 1);
  EXPECT_EQ(small.pixels[0], 100);  // (0 + 100 + 200 + 100) / 4
  EXPECT_EQ(small.pixels[1], 25);   // (10 + 20 + 30 + 40) / 4
}

TEST(Grid, PlacesTilesAtTheDocumentedOffsets) {
  // Three tiles of different sizes in two columns: cells are 5x4 (the largest), gap 2.
  std::vector<Image8> tiles{constant(5, 3, {10, 0, 0}), constant(4, 4, {20, 0, 0}), constant(2, 2, {30, 0, 0})};
  const Image8 g = grid(tiles, 2, 2, {255, 255, 255});
  EXPECT_EQ(g.width, 2 * (5 + 2) + 2);
  EXPECT_EQ(g.height, 2 * (4 + 2) + 2);
  EXPECT_EQ(g.channels, 3);
  const auto red = [&](int x, int y) { return int(g.pixels[(size_t(y) * g.width + x) * 3]); };
  EXPECT_EQ(red(0, 0), 255);
  EXPECT_EQ(red(2, 2), 10);   // tile 0 at (2, 2)
  EXPECT_EQ(red(6, 4), 10);
  EXPECT_EQ(red(2, 5), 255);  // below tile 0, inside its cell
  EXPECT_EQ(red(9, 2), 20);   // tile 1 at (2 + 7, 2)
  EXPECT_EQ(red(12, 5), 20);
  EXPECT_EQ(red(13, 5), 255);
  EXPECT_EQ(red(2, 8), 30);   // tile 2 at (2, 2 + 6)
  EXPECT_EQ(red(3, 9), 30);
  EXPECT_EQ(red(9, 8), 255);  // the empty cell
  // Fewer tiles than columns: the grid is only as wide as the tiles.
  EXPECT_EQ(grid(std::span(tiles).first(1), 4, 3).width, 5 + 2 * 3);
}

TEST(Overlay, BadArgumentsThrow) {
  const auto mask = rectangle(1, 1, 2, 2);
  Image8 image = pattern();
  Image8 gray{kW, kH, 1, std::vector<uint8_t>(kW * kH)};
  const std::vector<uint8_t> short_mask(kW * kH - 1);
  EXPECT_THROW(mask_contour(short_mask, kW, kH), std::invalid_argument);
  EXPECT_THROW(mask_contour(mask, 0, kH), std::invalid_argument);
  EXPECT_THROW(dilate(mask, kW, kH, -1), std::invalid_argument);
  EXPECT_THROW(draw_contour(image, short_mask, {}), std::invalid_argument);
  EXPECT_THROW(draw_contour(gray, mask, {}), std::invalid_argument);
  EXPECT_THROW(draw_contour(image, mask, {}, 0), std::invalid_argument);
  EXPECT_THROW(tint_mask(image, short_mask, {}), std::invalid_argument);
  EXPECT_THROW(tint_mask(gray, mask, {}), std::invalid_argument);
  EXPECT_THROW(tint_mask(image, mask, {}, 1.5), std::invalid_argument);
  EXPECT_THROW(resize_to_width(image, 0), std::invalid_argument);
  Image8 broken = image;
  broken.pixels.pop_back();
  EXPECT_THROW(resize_to_width(broken, 5), std::invalid_argument);
  const std::vector<Image8> tiles{image};
  EXPECT_THROW(grid(tiles, 0), std::invalid_argument);
  EXPECT_THROW(grid(tiles, -1), std::invalid_argument);
  EXPECT_THROW(grid(std::span<const Image8>(), 2), std::invalid_argument);
  const std::vector<Image8> gray_tiles{gray};
  EXPECT_THROW(grid(gray_tiles, 2), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
