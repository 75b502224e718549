// DeepIM's zoom-in window (docs/environment.md): the crop of the image that the state is
// resampled from, centred on the projection of the current translation and large enough to hold
// both the observed (target) box and the rendered mask's box.
#pragma once

#include <optional>

#include <glm/glm.hpp>

#include "engine/geometry.h"
#include "engine/mask_stats.h"

namespace posefree {

// Width / height of every zoomed crop: the policy's state window and the reward's frame (the
// 640x480 aspect, as in DeepIM). The state and frame rasters are sized to it (64x48, 128x96).
constexpr double kZoomAspect = 4.0 / 3.0;

struct ZoomConfig {
  double scale = 1.4;            // crop half-height = scale * the largest extent around the centre
  double aspect = kZoomAspect;   // crop width / height
  double min_half_height_px = 4.0;  // floor, so that a vanishing object still gets a window
};

// With c the projection of the pose's translation (edge coordinates) and, over both boxes,
// left = c.x - x_min, right = x_max - c.x, up = c.y - y_min, down = y_max - c.y (boxes span
// [x, x + w) in edge coordinates):
//   half_height = max(left / aspect, right / aspect, up, down, min_half_height_px)
//   window height = 2 * scale * half_height, width = height * aspect, centred on c.
// (With the 4/3 aspect, left / aspect is DeepIM's 0.75 left.) `rendered` is empty when the
// rendered mask is. Throws std::invalid_argument when the translation is not in front of the
// camera or the config is not positive.
Window zoom_window(const Pose& pose, const Intrinsics& K, const BoundingBox& observed,
                   const std::optional<BoundingBox>& rendered, const ZoomConfig& config = {});

}  // namespace posefree
