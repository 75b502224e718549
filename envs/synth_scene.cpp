// Drawing the scenes (envs/synth_scene.h): poses that fit the padded raster and do not overlap
// too much, the objects of each image, and the lights.
#include "envs/synth_scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>

#include "engine/views.h"

namespace posefree::synth_detail {
namespace {

// Draws per image before giving up on fitting the object into the padded raster; with sane
// settings nearly every draw fits, so running out means the settings cannot work.
constexpr int kMaxPoseDraws = 1000;

}  // namespace

ModelShape model_shape(const Mesh& mesh, int obj_id) {
  const Bounds b = mesh_bounds(mesh);
  ModelShape m{obj_id, (glm::dvec3(b.min) + glm::dvec3(b.max)) * 0.5, mesh_diameter(mesh) / 2, {},
               mesh.positions};
  for (int i = 0; i < 8; ++i)
    m.corners[i] = {i & 1 ? b.max.x : b.min.x, i & 2 ? b.max.y : b.min.y, i & 4 ? b.max.z : b.min.z};
  return m;
}

void check_margin(const SynthConfig& c, const ModelShape& m) {
  const double mx = c.centre_margin * c.K.fx * m.radius / c.min_distance_mm;
  const double my = c.centre_margin * c.K.fy * m.radius / c.min_distance_mm;
  if (2 * mx >= c.width || 2 * my >= c.height)
    bad_config(fmt::format("at {} mm object {} (diameter {:.1f} mm) is too large for a {}x{} image "
                           "with centre_margin {}: increase the minimum distance",
                           c.min_distance_mm, m.obj_id, 2 * m.radius, c.width, c.height,
                           c.centre_margin));
}

namespace {

// True when the model's box, hence the mesh, lies in front of the near plane and inside the
// padded raster: the projection of the box is the hull of its projected corners.
bool fits(const Pose& pose, const ModelShape& m, const PaddedRaster& p) {
  for (const glm::dvec3& corner : m.corners) {
    const glm::dvec3 q = pose.R * corner + pose.t;
    if (!(q.z > kDefaultNearMm)) return false;
    const glm::dvec2 uv = project(p.K, q) + 0.5;  // edge coordinates
    if (uv.x <= 0 || uv.y <= 0 || uv.x >= p.width || uv.y >= p.height) return false;
  }
  return true;
}

// `R` turned about a uniformly random axis by an angle ~ N(0, spread_deg).
glm::dmat3 perturbed(const glm::dmat3& R, double spread_deg, std::mt19937& rng) {
  std::normal_distribution<double> n;
  const glm::dvec3 axis = glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
  const double angle = n(rng) * spread_deg * std::numbers::pi / 180;
  return glm::dmat3(glm::rotate(glm::dmat4(1.0), angle, axis)) * R;
}

// One draw as envs/synth.h describes; the caller checks that it fits. `rotations` empty: uniform.
Pose draw_pose(std::mt19937& rng, const SynthConfig& c, const ModelShape& m,
               std::span<const glm::dmat3> rotations) {
  using U = std::uniform_real_distribution<double>;
  Pose pose;
  if (rotations.empty()) {
    pose.R = random_rotation(rng);
  } else {
    const size_t pick = std::uniform_int_distribution<size_t>(0, rotations.size() - 1)(rng);
    pose.R = perturbed(rotations[pick], c.rotation_spread_deg, rng);
  }
  const double z = U(c.min_distance_mm, c.max_distance_mm)(rng);
  const double mx = c.centre_margin * c.K.fx * m.radius / z;
  const double my = c.centre_margin * c.K.fy * m.radius / z;
  // Edge coordinates [mx, W - mx] are OpenCV coordinates [mx - 0.5, W - mx - 0.5].
  const double u = U(mx - 0.5, c.width - mx - 0.5)(rng);
  const double v = U(my - 0.5, c.height - my - 0.5)(rng);
  const glm::dvec3 centre_cam((u - c.K.cx) * z / c.K.fx, (v - c.K.cy) * z / c.K.fy, z);
  pose.t = centre_cam - pose.R * m.centre;
  return pose;
}

Box projected_box(const Pose& pose, const ModelShape& m, const Intrinsics& K) {
  Box box;
  for (const glm::vec3& vertex : m.vertices) {
    const glm::dvec2 uv = project(K, pose.R * glm::dvec3(vertex) + pose.t);
    box.min = glm::min(box.min, uv);
    box.max = glm::max(box.max, uv);
  }
  return box;
}

// Their intersection as a fraction of the smaller box (1 when one of them is degenerate).
double overlap(const Box& a, const Box& b) {
  const Box both{glm::max(a.min, b.min), glm::min(a.max, b.max)};
  const double smaller = std::min(a.area(), b.area());
  return smaller > 0 ? both.area() / smaller : 1.0;
}

// The objects image i shows (indices into the list of n): k distinct ones drawn uniformly, or
// the whole list in order when it is no longer than k, which draws nothing from the stream (so
// a one-object dataset is what it was before scenes had several objects).
std::vector<int> choose_objects(int n, int k, std::mt19937& rng) {
  std::vector<int> all(size_t(n), 0);
  std::iota(all.begin(), all.end(), 0);
  if (n <= k) return all;
  for (int i = 0; i < k; ++i) std::swap(all[i], all[std::uniform_int_distribution<int>(i, n - 1)(rng)]);
  all.resize(size_t(k));
  return all;
}

[[noreturn]] void no_pose_fits(const SynthConfig& c, int im_id, const ModelShape& m, int overlapping) {
  const std::string outside = "behind the near plane or more than half an image beyond the border";
  if (overlapping == 0)
    throw std::runtime_error(fmt::format(
        "synth: image {}: {} pose draws put part of object {} (diameter {:.1f} mm) {}: increase the "
        "distances", im_id, kMaxPoseDraws, m.obj_id, 2 * m.radius, outside));
  throw std::runtime_error(fmt::format(
      "synth: image {}: {} pose draws found no place for object {} (diameter {:.1f} mm): {} "
      "overlapped an instance placed before by more than max_overlap {} of the smaller box, the "
      "others put part of it {}: lower per_image, or raise max_overlap, the distances or the image "
      "size", im_id, kMaxPoseDraws, m.obj_id, 2 * m.radius, overlapping, c.max_overlap, outside));
}

}  // namespace

std::vector<Scene> draw_scenes(const SynthConfig& c, const std::vector<ModelShape>& shapes,
                               const std::vector<std::vector<glm::dmat3>>& rotations,
                               const PaddedRaster& p) {
  std::mt19937 rng(c.seed);
  const int k = std::min(c.per_image, int(shapes.size()));
  std::vector<Scene> scenes;
  for (int i = 0; i < c.images; ++i) {
    Scene scene;
    std::vector<Box> boxes;
    for (const int object : choose_objects(int(shapes.size()), k, rng)) {
      const ModelShape& m = shapes[object];
      for (int draw = 0, overlapping = 0;; ++draw) {
        if (draw == kMaxPoseDraws) no_pose_fits(c, i, m, overlapping);
        const Pose pose = draw_pose(rng, c, m, rotations[object]);
        if (!fits(pose, m, p)) continue;
        if (k > 1) {
          const Box box = projected_box(pose, m, c.K);
          if (std::any_of(boxes.begin(), boxes.end(),
                          [&](const Box& b) { return overlap(box, b) > c.max_overlap; })) {
            ++overlapping;
            continue;
          }
          boxes.push_back(box);
        }
        scene.push_back({object, pose});
        break;
      }
    }
    scenes.push_back(std::move(scene));
  }
  return scenes;
}

ImageLight draw_light(const SynthConfig& c, int im_id) {
  using U = std::uniform_real_distribution<double>;
  std::seed_seq seeds{c.seed, uint32_t(im_id), kLightStream};
  std::mt19937 rng(seeds);
  // Uniform over the cap of directions within 60 deg of the view direction (+z): the light
  // shines from around the camera, so the direction towards it is within 60 deg of -z.
  const double cos_theta = U(0.5, 1.0)(rng), phi = U(0.0, 2 * std::numbers::pi)(rng);
  const double sin_theta = std::sqrt(1 - cos_theta * cos_theta);
  ImageLight light;
  light.shading.to_light = glm::vec3(sin_theta * std::cos(phi), sin_theta * std::sin(phi), -cos_theta);
  light.shading.ambient = float(U(0.2, 0.5)(rng));
  light.shading.diffuse = float(U(0.6, 1.2)(rng));
  for (int ch = 0; ch < 3; ++ch) light.gain[ch] = U(0.85, 1.15)(rng);
  return light;
}

}  // namespace posefree::synth_detail
