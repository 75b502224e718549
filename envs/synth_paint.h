// Painting an image: the instances composited by depth over a random background, then the
// occluders and the noise, each from the image's own streams.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "engine/image_io.h"
#include "engine/mask_stats.h"
#include "envs/synth.h"
#include "envs/synth_scene.h"

namespace posefree::synth_detail {

// What one instance's renders give: its mask, depth (camera Z in mm, 0 outside it) and
// colour in the image, and its whole silhouette's statistics (the padded render).
struct InstanceRender {
  std::span<const uint8_t> mask;
  std::span<const float> depth;
  std::span<const uint8_t> colour;
  MaskStats whole;
};

// An image as seen: its colours, and per pixel 1 + the instance seen there (0: background or
// an occluder). `light` is null for the headlight.
struct Composite {
  Image8 rgb;
  std::vector<uint8_t> owner;
};

Composite compose(const SynthConfig& c, int im_id, std::span<const InstanceRender> instances,
                  const ImageLight* light);

}  // namespace posefree::synth_detail
