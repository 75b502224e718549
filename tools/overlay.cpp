#include "tools/overlay.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace posefree {
namespace {

size_t pixel_count(int width, int height) { return size_t(width) * size_t(height); }

void check_mask(std::span<const uint8_t> mask, int width, int height, const char* what) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument(fmt::format("{}: size {}x{} is not positive", what, width, height));
  if (mask.size() != pixel_count(width, height))
    throw std::invalid_argument(fmt::format("{}: mask has {} bytes, a {}x{} image needs {}", what,
                                            mask.size(), width, height, pixel_count(width, height)));
}

void check_rgb(const Image8& rgb, const char* what) {
  if (rgb.channels != 3)
    throw std::invalid_argument(fmt::format("{}: image has {} channels, not 3 (RGB)", what, rgb.channels));
  if (rgb.width <= 0 || rgb.height <= 0 || rgb.pixels.size() != pixel_count(rgb.width, rgb.height) * 3)
    throw std::invalid_argument(fmt::format("{}: {}x{} RGB image holds {} bytes", what, rgb.width,
                                            rgb.height, rgb.pixels.size()));
}

// Sets out[i] = 255 where any of in[i - r*stride .. i + r*stride] along one line of `n` samples
// is nonzero: one axis of a square dilation, by a running count of nonzero samples in the window.
void dilate_line(const uint8_t* in, uint8_t* out, int n, ptrdiff_t stride, int r) {
  int count = 0;
  for (int i = 0; i < std::min(r, n); ++i) count += in[i * stride] != 0;
  for (int i = 0; i < n; ++i) {
    if (i + r < n) count += in[(i + r) * stride] != 0;
    if (i - r - 1 >= 0) count -= in[(i - r - 1) * stride] != 0;
    out[i * stride] = count > 0 ? 255 : 0;
  }
}

// Box-filter weights of one axis: output sample j covers source [j * s, (j + 1) * s), s = n / m;
// each source sample weighs the length of its overlap, normalised so that weights sum to 1.
struct Tap {
  int first = 0;
  std::vector<double> weights;
};

std::vector<Tap> box_taps(int n, int m) {
  std::vector<Tap> taps(static_cast<size_t>(m));
  const double s = double(n) / m;
  for (int j = 0; j < m; ++j) {
    const double a = j * s, b = std::min(double(n), (j + 1) * s);
    Tap& tap = taps[size_t(j)];
    tap.first = std::min(n - 1, int(std::floor(a)));
    double total = 0;
    for (int i = tap.first; i < n && i < b; ++i) {
      const double w = std::min(b, i + 1.0) - std::max(a, double(i));
      tap.weights.push_back(w);
      total += w;
    }
    for (double& w : tap.weights) w /= total;
  }
  return taps;
}

}  // namespace

std::vector<uint8_t> mask_contour(std::span<const uint8_t> mask, int width, int height) {
  check_mask(mask, width, height, "mask_contour");
  std::vector<uint8_t> out(mask.size(), 0);
  const auto inside = [&](int x, int y) { return mask[size_t(y) * width + x] != 0; };
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      if (!inside(x, y)) continue;
      const bool border = x == 0 || y == 0 || x == width - 1 || y == height - 1;
      if (border || !inside(x - 1, y) || !inside(x + 1, y) || !inside(x, y - 1) || !inside(x, y + 1))
        out[size_t(y) * width + x] = 255;
    }
  return out;
}

std::vector<uint8_t> dilate(std::span<const uint8_t> mask, int width, int height, int radius) {
  check_mask(mask, width, height, "dilate");
  if (radius < 0) throw std::invalid_argument(fmt::format("dilate: radius {} is negative", radius));
  std::vector<uint8_t> rows(mask.size()), out(mask.size());
  // A square is separable: dilate each row, then each column of the result.
  for (int y = 0; y < height; ++y)
    dilate_line(mask.data() + size_t(y) * width, rows.data() + size_t(y) * width, width, 1, radius);
  for (int x = 0; x < width; ++x) dilate_line(rows.data() + x, out.data() + x, height, width, radius);
  return out;
}

void draw_lines(Image8& rgb, std::span<const uint8_t> lines, Rgb colour, int thickness) {
  check_rgb(rgb, "draw_lines");
  check_mask(lines, rgb.width, rgb.height, "draw_lines");
  if (thickness < 1) throw std::invalid_argument(fmt::format("draw_lines: thickness {} is below 1", thickness));
  const std::vector<uint8_t> band = dilate(lines, rgb.width, rgb.height, thickness - 1);
  for (size_t i = 0; i < band.size(); ++i)
    if (band[i]) {
      rgb.pixels[3 * i] = colour.r;
      rgb.pixels[3 * i + 1] = colour.g;
      rgb.pixels[3 * i + 2] = colour.b;
    }
}

void draw_contour(Image8& rgb, std::span<const uint8_t> mask, Rgb colour, int thickness) {
  check_rgb(rgb, "draw_contour");
  check_mask(mask, rgb.width, rgb.height, "draw_contour");
  draw_lines(rgb, mask_contour(mask, rgb.width, rgb.height), colour, thickness);
}

void tint_mask(Image8& rgb, std::span<const uint8_t> mask, Rgb colour, double alpha) {
  check_rgb(rgb, "tint_mask");
  check_mask(mask, rgb.width, rgb.height, "tint_mask");
  if (!(alpha >= 0 && alpha <= 1)) throw std::invalid_argument(fmt::format("tint_mask: alpha {} is not in [0, 1]", alpha));
  const uint8_t c[3] = {colour.r, colour.g, colour.b};
  for (size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    for (int k = 0; k < 3; ++k) {
      uint8_t& p = rgb.pixels[3 * i + k];
      p = uint8_t(std::lround((1 - alpha) * p + alpha * c[k]));
    }
  }
}

Image8 resize_to_width(const Image8& image, int width) {
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0 ||
      image.pixels.size() != pixel_count(image.width, image.height) * image.channels)
    throw std::invalid_argument(fmt::format("resize_to_width: {}x{} image of {} channels holds {} bytes",
                                            image.width, image.height, image.channels, image.pixels.size()));
  if (width <= 0) throw std::invalid_argument(fmt::format("resize_to_width: width {} is not positive", width));
  const int height = std::max(1, int(std::lround(double(width) * image.height / image.width)));
  const int c = image.channels;
  const auto tx = box_taps(image.width, width), ty = box_taps(image.height, height);
  // Rows first, into doubles, so that rounding happens once.
  std::vector<double> rows(size_t(image.height) * width * c, 0.0);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < width; ++x)
      for (size_t k = 0; k < tx[x].weights.size(); ++k) {
        const uint8_t* src = &image.pixels[(size_t(y) * image.width + tx[x].first + k) * c];
        double* dst = &rows[(size_t(y) * width + x) * c];
        for (int ch = 0; ch < c; ++ch) dst[ch] += tx[x].weights[k] * src[ch];
      }
  Image8 out{width, height, c, std::vector<uint8_t>(pixel_count(width, height) * c)};
  std::vector<double> acc(static_cast<size_t>(c));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      std::fill(acc.begin(), acc.end(), 0.0);
      for (size_t k = 0; k < ty[y].weights.size(); ++k) {
        const double* src = &rows[((ty[y].first + k) * width + x) * c];
        for (int ch = 0; ch < c; ++ch) acc[ch] += ty[y].weights[k] * src[ch];
      }
      for (int ch = 0; ch < c; ++ch)
        out.pixels[(size_t(y) * width + x) * c + ch] = uint8_t(std::clamp(std::lround(acc[ch]), 0L, 255L));
    }
  return out;
}

Image8 grid(std::span<const Image8> tiles, int columns, int gap, Rgb background) {
  if (tiles.empty()) throw std::invalid_argument("grid: no tiles");
  if (columns <= 0) throw std::invalid_argument(fmt::format("grid: columns {} is not positive", columns));
  if (gap < 0) throw std::invalid_argument(fmt::format("grid: gap {} is negative", gap));
  int cell_w = 0, cell_h = 0;
  for (const Image8& t : tiles) {
    check_rgb(t, "grid");
    cell_w = std::max(cell_w, t.width);
    cell_h = std::max(cell_h, t.height);
  }
  const int n = int(tiles.size());
  const int cols = std::min(columns, n), rows = (n + columns - 1) / columns;
  Image8 out{cols * (cell_w + gap) + gap, rows * (cell_h + gap) + gap, 3, {}};
  out.pixels.resize(pixel_count(out.width, out.height) * 3);
  for (size_t i = 0; i < out.pixels.size(); i += 3) {
    out.pixels[i] = background.r;
    out.pixels[i + 1] = background.g;
    out.pixels[i + 2] = background.b;
  }
  for (int i = 0; i < n; ++i) {
    const Image8& t = tiles[size_t(i)];
    const int x0 = gap + (i % columns) * (cell_w + gap), y0 = gap + (i / columns) * (cell_h + gap);
    for (int y = 0; y < t.height; ++y)
      std::copy_n(&t.pixels[size_t(y) * t.width * 3], size_t(t.width) * 3,
                  &out.pixels[(size_t(y0 + y) * out.width + x0) * 3]);
  }
  return out;
}

}  // namespace posefree
