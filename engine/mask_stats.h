// What a reward needs from one rendered mask and its target: areas, overlap, centroid, box.
// The GPU reductions produce exactly these numbers; this header also holds the CPU computation
// that tests and the conventional (read-back) pipeline use.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace posefree {

struct BoundingBox {
  int x = 0, y = 0, width = 0, height = 0;  // BOP convention: top-left pixel and pixel counts
  bool operator==(const BoundingBox&) const = default;
};

struct MaskStats {
  uint32_t area = 0;          // rendered-mask pixels
  uint32_t target_area = 0;   // target-mask pixels
  uint32_t intersection = 0;  // pixels in both
  // Pixels in either, less the rendered pixels of the target's ignore region (see
  // compute_mask_stats): a pose may reach into where an occluder hides it at no cost.
  uint32_t union_area = 0;
  // Mean pixel coordinate of the rendered mask in OpenCV pixel coordinates (pixel (i, j) is at
  // (i, j)); empty when the mask is empty.
  std::optional<glm::dvec2> centroid;
  std::optional<BoundingBox> bbox;  // tight box of the rendered mask; empty when the mask is

  // Intersection over union; 0 when both masks are empty (never NaN).
  double iou() const { return union_area == 0 ? 0.0 : double(intersection) / double(union_area); }
};

// The bit masks of `count` byte masks of width x height (nonzero = set), as the GPU keeps targets
// (layout: shaders/gpu_layouts.h; pack_masks.comp makes the same): bit x % 32 of word
// y * ceil(width / 32) + x / 32 of each mask is pixel (x, y).
std::vector<uint32_t> pack_mask_bits(std::span<const uint8_t> masks, int width, int height, int count);

// Sets s.centroid and s.bbox (none where s.area is 0) from the sums and bounds of the mask's
// pixel coordinates: the tail that every way of counting a mask shares.
void set_centroid_and_box(MaskStats& s, uint64_t sum_x, uint64_t sum_y, int min_x, int min_y, int max_x, int max_y);

// Stats of `mask` (W*H bytes, row-major, nonzero = inside) against `target` (same layout, may be
// empty for "no target": target_area, intersection = 0 and union = area). `ignore` (same layout,
// may be empty; nonzero where the target's object may be hidden, e.g. other objects' visible
// parts, and never inside the target) leaves the rendered pixels it covers out of the union, so
// that a pose is neither rewarded nor penalised for what an occluder would hide.
MaskStats compute_mask_stats(std::span<const uint8_t> mask, std::span<const uint8_t> target,
                             int width, int height, std::span<const uint8_t> ignore = {});

}  // namespace posefree
