#include "envs/zoom.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace posefree {
namespace {

// The largest extent of `box` around `c` in the four directions, as (left, right, up, down).
glm::dvec4 extents(const BoundingBox& box, const glm::dvec2& c) {
  return {c.x - box.x, box.x + box.width - c.x, c.y - box.y, box.y + box.height - c.y};
}

}  // namespace

Window zoom_window(const Pose& pose, const Intrinsics& K, const BoundingBox& observed,
                   const std::optional<BoundingBox>& rendered, const ZoomConfig& config) {
  if (!(pose.t.z > 0) || !std::isfinite(pose.t.x) || !std::isfinite(pose.t.y))
    throw std::invalid_argument("zoom window: the pose's translation must be finite and in front of the camera");
  if (!(config.scale > 0 && config.aspect > 0 && config.min_half_height_px > 0))
    throw std::invalid_argument("zoom window: scale, aspect and min_half_height_px must be positive");
  const glm::dvec2 c = project(K, pose.t) + 0.5;  // edge coordinates
  glm::dvec4 e = extents(observed, c);
  if (rendered) e = glm::max(e, extents(*rendered, c));
  const double half_height = std::max({e.x / config.aspect, e.y / config.aspect, e.z, e.w,
                                       config.min_half_height_px});
  const double h = 2.0 * config.scale * half_height;
  const double w = h * config.aspect;
  return {c.x - 0.5 * w, c.y - 0.5 * h, w, h};
}

}  // namespace posefree
