#include "engine/views.h"

#include <cmath>
#include <numbers>

namespace posefree {
namespace {

// Rotation whose camera looks at the object from direction `dir` (object frame), rolled by `roll`.
glm::dmat3 look_from(const glm::dvec3& dir, double roll) {
  const glm::dvec3 z = -glm::normalize(dir);  // camera forward, in object coordinates
  const glm::dvec3 helper = std::abs(z.y) < 0.9 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
  const glm::dvec3 x = glm::normalize(glm::cross(helper, z));
  const glm::dvec3 y = glm::cross(z, x);
  // Rows of R (object -> camera) are the camera axes in object coordinates.
  glm::dmat3 R_rows = glm::transpose(glm::dmat3(x, y, z));
  const double c = std::cos(roll), s = std::sin(roll);
  const glm::dmat3 roll_z = glm::transpose(glm::dmat3(c, -s, 0, s, c, 0, 0, 0, 1));
  return roll_z * R_rows;
}

// Intrinsics framing a resolution-pixel raster (focal 1.5 x resolution, centred) and the
// distance at which the object's diameter spans `fill` of it.
struct Framing {
  Intrinsics K;
  double distance;
  glm::dvec3 centre;  // object's bounding-box centre, object frame
};

Framing frame(const Mesh& mesh, int width, int height, double fill) {
  const int resolution = std::max(width, height);
  const Bounds b = mesh_bounds(mesh);
  const Intrinsics K{1.5 * resolution, 1.5 * resolution, (width - 1) * 0.5, (height - 1) * 0.5};
  return {K, K.fx * mesh_diameter(mesh) / (fill * resolution),
          (glm::dvec3(b.min) + glm::dvec3(b.max)) * 0.5};
}

}  // namespace

glm::dmat3 random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> n;
  const glm::dvec4 q = glm::normalize(glm::dvec4(n(rng), n(rng), n(rng), n(rng)));
  const double w = q.x, x = q.y, y = q.z, z = q.w;
  // Rows of the rotation matrix of quaternion (w, x, y, z), transposed into GLM's columns.
  return glm::transpose(glm::dmat3(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                                   2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                                   2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)));
}

std::vector<Hypothesis> standard_views(const Mesh& mesh, int resolution, int views, double fill) {
  const Framing f = frame(mesh, resolution, resolution, fill);
  std::vector<Hypothesis> out;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < views; ++i) {
    const double y = 1.0 - 2.0 * (i + 0.5) / views;
    const double r = std::sqrt(1.0 - y * y);
    const glm::dvec3 dir(r * std::cos(golden * i), y, r * std::sin(golden * i));
    Hypothesis h;
    h.pose.R = look_from(dir, 0.7 * i);
    h.pose.t = glm::dvec3(0, 0, f.distance) - h.pose.R * f.centre;
    h.K = f.K;
    out.push_back(h);
  }
  return out;
}

std::vector<Hypothesis> random_views(const Mesh& mesh, int count, int width, int height,
                                     double fill, uint32_t seed) {
  const Framing f = frame(mesh, width, height, fill);
  std::mt19937 rng(seed);
  std::normal_distribution<double> jitter(0.0, 0.05 * std::max(width, height));
  std::vector<Hypothesis> out(count);
  for (Hypothesis& h : out) {
    h.pose.R = random_rotation(rng);
    h.pose.t = glm::dvec3(0, 0, f.distance) - h.pose.R * f.centre;
    h.K = f.K;
    h.K.cx += jitter(rng);
    h.K.cy += jitter(rng);
  }
  return out;
}

}  // namespace posefree
