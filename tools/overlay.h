// CPU drawing for pictures of pose estimates (posefree viz): mask contours and tints on RGB
// images, downscaling, and grids of pictures. Masks are one byte a pixel, row-major, nonzero =
// inside, the image's size. Every function throws std::invalid_argument for a size mismatch, an
// image that is not 3-channel RGB (resize_to_width takes any channel count) or a bad parameter.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "engine/image_io.h"

namespace posefree {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
};

// The boundary of a mask: 255 on each inside pixel that has a 4-neighbour outside the mask or
// lies on the image border, 0 elsewhere. A filled rectangle gives its 1-px outline.
std::vector<uint8_t> mask_contour(std::span<const uint8_t> mask, int width, int height);

// 255 on every pixel within Chebyshev distance `radius` (>= 0) of a nonzero pixel of `mask`,
// i.e. `radius` steps of 8-neighbourhood (3x3 square) dilation; 0 elsewhere.
std::vector<uint8_t> dilate(std::span<const uint8_t> mask, int width, int height, int radius);

// Sets `colour` on the pixels of `rgb` within thickness - 1 pixels (Chebyshev distance) of a
// nonzero pixel of `lines`; all other pixels are left as they are. Thickness 1 draws the lines
// as given; 2 adds one pixel all round, so a contour straddles the silhouette's edge.
void draw_lines(Image8& rgb, std::span<const uint8_t> lines, Rgb colour, int thickness = 2);

// draw_lines of mask_contour(mask): the outline of a mask, `thickness` as above.
void draw_contour(Image8& rgb, std::span<const uint8_t> mask, Rgb colour, int thickness = 2);

// Blends `colour` into the pixels inside `mask`, each channel
//   out = round((1 - alpha) * in + alpha * colour),  alpha in [0, 1];
// pixels outside are left as they are.
void tint_mask(Image8& rgb, std::span<const uint8_t> mask, Rgb colour, double alpha = 0.4);

// The image scaled to `width` (> 0) pixels wide and round(width * height / image.width) (at
// least 1) high, any channel count. Box filter: each output pixel is the area-weighted mean of
// the source pixels its footprint covers, so a constant image stays constant and downscaling
// does not alias.
Image8 resize_to_width(const Image8& image, int width);

// The tiles (RGB, any sizes, at least one) in rows of `columns` (> 0) on `background`. Every
// cell is as large as the largest tile (cell_w x cell_h); tile i goes to column c = i % columns
// and row r = i / columns, its top-left corner at
//   x = gap + c * (cell_w + gap),  y = gap + r * (cell_h + gap),
// so the grid is min(columns, n) * (cell_w + gap) + gap wide and rows * (cell_h + gap) + gap
// high, gap (>= 0) pixels of background around and between the cells.
Image8 grid(std::span<const Image8> tiles, int columns, int gap = 4, Rgb background = {255, 255, 255});

}  // namespace posefree
