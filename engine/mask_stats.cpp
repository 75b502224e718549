#include "engine/mask_stats.h"

#include <algorithm>
#include <stdexcept>

namespace posefree {

MaskStats compute_mask_stats(std::span<const uint8_t> mask, std::span<const uint8_t> target,
                             int width, int height, std::span<const uint8_t> ignore) {
  const size_t n = size_t(width) * size_t(height);
  if (mask.size() != n || (!target.empty() && target.size() != n) || (!ignore.empty() && ignore.size() != n))
    throw std::invalid_argument("compute_mask_stats: mask/target/ignore size does not match width*height");
  MaskStats s;
  uint64_t sum_x = 0, sum_y = 0;
  int min_x = width, min_y = height, max_x = -1, max_y = -1;
  for (int y = 0; y < height; ++y) {
    const uint8_t* m = mask.data() + size_t(y) * width;
    const uint8_t* t = target.empty() ? nullptr : target.data() + size_t(y) * width;
    const uint8_t* ig = ignore.empty() ? nullptr : ignore.data() + size_t(y) * width;
    for (int x = 0; x < width; ++x) {
      const bool in_m = m[x] != 0;
      const bool in_t = t && t[x] != 0;
      const bool in_ig = ig && ig[x] != 0 && !in_t;
      s.target_area += in_t;
      s.intersection += in_m && in_t;
      s.union_area += (in_m && !in_ig) || in_t;
      if (in_m) {
        ++s.area;
        sum_x += x;
        sum_y += y;
        min_x = std::min(min_x, x);
        max_x = std::max(max_x, x);
        min_y = std::min(min_y, y);
        max_y = std::max(max_y, y);
      }
    }
  }
  set_centroid_and_box(s, sum_x, sum_y, min_x, min_y, max_x, max_y);
  return s;
}

std::vector<uint32_t> pack_mask_bits(std::span<const uint8_t> masks, int width, int height, int count) {
  const int words = (width + 31) / 32;
  std::vector<uint32_t> out(size_t(count) * height * words, 0);
  for (size_t row = 0; row < size_t(count) * height; ++row)
    for (int x = 0; x < width; ++x)
      if (masks[row * width + x]) out[row * words + x / 32] |= 1u << (x % 32);
  return out;
}

void set_centroid_and_box(MaskStats& s, uint64_t sum_x, uint64_t sum_y, int min_x, int min_y, int max_x, int max_y) {
  if (s.area == 0) return;
  s.centroid = glm::dvec2(double(sum_x) / s.area, double(sum_y) / s.area);
  s.bbox = BoundingBox{min_x, min_y, max_x - min_x + 1, max_y - min_y + 1};
}

}  // namespace posefree
