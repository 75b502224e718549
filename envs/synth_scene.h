// The scenes' draws: every image's objects and poses, from the one pose stream, and each
// image's random light, from a stream of its own.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "engine/geometry.h"
#include "engine/image_export.h"
#include "engine/mesh.h"
#include "envs/synth.h"
#include "envs/synth_config.h"

namespace posefree::synth_detail {

// Separate each image's background (and noise), occluder and light streams from the pose
// stream of the same seed and from each other.
inline constexpr uint32_t kBackgroundStream = 0x62676e64;
inline constexpr uint32_t kOccluderStream = 0x6f63636c;
inline constexpr uint32_t kLightStream = 0x6c676874;

// What the pose draw needs of a model: its box centre, size and corners, and its vertices for
// the projected box (object frame).
struct ModelShape {
  int obj_id = 0;
  glm::dvec3 centre{0.0};
  double radius = 0;  // half the diameter: the object's size for the margin
  std::array<glm::dvec3, 8> corners;
  std::span<const glm::vec3> vertices;  // the mesh's, which outlives the shape
};

ModelShape model_shape(const Mesh& mesh, int obj_id);

// The margin must leave room for the centre even at the nearest distance, where the object is
// largest; otherwise no draw could ever succeed.
void check_margin(const SynthConfig& c, const ModelShape& m);

// The box of an instance's projected vertices (pixels): its silhouette's box, up to rasterisation.
struct Box {
  glm::dvec2 min{std::numeric_limits<double>::infinity()};
  glm::dvec2 max{-std::numeric_limits<double>::infinity()};
  double area() const { return std::max(0.0, max.x - min.x) * std::max(0.0, max.y - min.y); }
};

// One object instance of an image: its object (index into the object list) and pose.
struct Instance {
  int object = 0;
  Pose pose;
};
using Scene = std::vector<Instance>;

// Every image's instances, image by image from one stream, so that the dataset does not depend
// on the batch size. Each instance is drawn until it fits and, among several, until its box
// overlaps none of those placed before it by more than max_overlap.
std::vector<Scene> draw_scenes(const SynthConfig& c, const std::vector<ModelShape>& shapes,
                               const std::vector<std::vector<glm::dmat3>>& rotations,
                               const PaddedRaster& p);

// One image's random light (see envs/synth.h): its own stream, so that it changes nothing else.
struct ImageLight {
  ExportLighting shading;
  glm::dvec3 gain{1.0};  // per-channel factor on the objects' colour
};

ImageLight draw_light(const SynthConfig& c, int im_id);

}  // namespace posefree::synth_detail
