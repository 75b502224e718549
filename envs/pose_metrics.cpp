#include "envs/pose_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <glm/gtc/quaternion.hpp>
#include <nanoflann.hpp>

#include "engine/mesh.h"

namespace posefree {
namespace {

constexpr double kDeg = 180.0 / M_PI;

void check_points(std::span<const glm::dvec3> points) {
  if (points.empty()) throw std::invalid_argument("pose metrics: no model points");
}

// |a - b| of two angles in degrees, wrapped into [0, 180].
double angle_difference(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

}  // namespace

double add_error(std::span<const glm::dvec3> points, const Pose& e, const Pose& g) {
  check_points(points);
  double sum = 0;
  for (const glm::dvec3& p : points) sum += glm::distance(e.R * p + e.t, g.R * p + g.t);
  return sum / double(points.size());
}

double proj2d_error(std::span<const glm::dvec3> points, const Pose& e, const Pose& g,
                    const Intrinsics& K) {
  check_points(points);
  double sum = 0;
  for (const glm::dvec3& p : points)
    sum += glm::distance(project(K, e.R * p + e.t), project(K, g.R * p + g.t));
  return sum / double(points.size());
}

double rotation_error_deg(const glm::dmat3& e, const glm::dmat3& g) {
  const glm::dmat3 d = e * glm::transpose(g);
  const double c = std::clamp((d[0][0] + d[1][1] + d[2][2] - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * kDeg;
}

double translation_error_mm(const glm::dvec3& e, const glm::dvec3& g) { return glm::distance(e, g); }

Viewpoint viewpoint(const Pose& pose) {
  const glm::dmat3 Rt = glm::transpose(pose.R);  // camera-to-object rotation
  const glm::dvec3 centre = -(Rt * pose.t);      // camera centre in the object's frame
  const double r = glm::length(centre);
  if (!(r > 0)) throw std::invalid_argument("viewpoint: the camera sits at the object's origin");
  const glm::dvec3 d = centre / r;
  Viewpoint v;
  v.azimuth = std::atan2(d.y, d.x) * kDeg;
  v.elevation = std::asin(std::clamp(d.z, -1.0, 1.0)) * kDeg;
  // Look-at frame: z towards the object, x horizontal; seen from straight above or below, the
  // object's y axis stands in for the vertical.
  const glm::dvec3 z = -d;
  glm::dvec3 x = glm::cross(z, glm::dvec3(0, 0, 1));
  if (glm::length(x) < 1e-9) x = glm::cross(z, glm::dvec3(0, 1, 0));
  x = glm::normalize(x);
  const glm::dvec3 y = glm::cross(z, x);
  const glm::dvec3 camera_x = Rt * glm::dvec3(1, 0, 0);  // the camera's x axis, object frame
  // The object turns in the image opposite to the camera's turn about its line of sight.
  v.in_plane = -std::atan2(glm::dot(camera_x, y), glm::dot(camera_x, x)) * kDeg;
  return v;
}

// nanoflann's dataset interface over the model points.
struct ModelPoints::Tree {
  struct Cloud {
    const std::vector<glm::dvec3>* points;
    size_t kdtree_get_point_count() const { return points->size(); }
    double kdtree_get_pt(size_t i, size_t dim) const { return (*points)[i][int(dim)]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const { return false; }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, 3>;
  Cloud cloud;
  Index index;
  explicit Tree(const std::vector<glm::dvec3>& p)
      : cloud{&p}, index(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {
    index.buildIndex();
  }
};

std::vector<Pose> symmetry_transformations(const BopObjectInfo& object, double max_step) {
  if (!(max_step > 0))
    throw std::invalid_argument("symmetry_transformations: max_step must be positive");
  std::vector<Pose> discrete{Pose{}};
  discrete.insert(discrete.end(), object.symmetries_discrete.begin(), object.symmetries_discrete.end());
  std::vector<Pose> continuous;  // every rotation of every continuous symmetry, the identity included
  for (const ContinuousSymmetry& c : object.symmetries_continuous) {
    const int steps = int(std::ceil(M_PI / max_step));
    for (int i = 0; i < steps; ++i) {
      const double angle = i * 2.0 * M_PI / steps;
      const glm::dmat3 R = glm::mat3_cast(glm::angleAxis(angle, glm::normalize(c.axis)));
      continuous.push_back({R, c.offset - R * c.offset});  // about the axis through the offset point
    }
  }
  if (continuous.empty()) return discrete;
  std::vector<Pose> out;
  out.reserve(discrete.size() * continuous.size());
  for (const Pose& d : discrete)
    for (const Pose& c : continuous) out.push_back({c.R * d.R, c.R * d.t + c.t});
  return out;
}

ModelPoints::ModelPoints(std::vector<glm::dvec3> points, std::vector<Pose> symmetries)
    : points_(std::move(points)), symmetries_(std::move(symmetries)) {
  check_points(points_);
  if (symmetries_.empty())
    throw std::invalid_argument("pose metrics: no symmetry transformation (not even the identity)");
  tree_ = std::make_unique<Tree>(points_);
}
ModelPoints::~ModelPoints() = default;
ModelPoints::ModelPoints(ModelPoints&& other) noexcept
    : points_(std::move(other.points_)),
      symmetries_(std::move(other.symmetries_)),
      tree_(std::move(other.tree_)) {
  if (tree_) tree_->cloud.points = &points_;
}

ModelPoints ModelPoints::of(const BopObjectInfo& object) {
  const Mesh mesh = load_mesh(object.model_eval.empty() ? object.model : object.model_eval);
  return ModelPoints(std::vector<glm::dvec3>(mesh.positions.begin(), mesh.positions.end()),
                     symmetry_transformations(object));
}

namespace {

// min over the symmetries S of max over the points of distance(estimate(p), truth(S(p))), where
// `distance` compares two camera-frame points; a symmetry stops as soon as it cannot win.
template <class Distance>
double max_symmetric_distance(std::span<const glm::dvec3> points, std::span<const Pose> symmetries,
                              const Pose& e, const Pose& g, Distance distance) {
  double best = std::numeric_limits<double>::infinity();
  for (const Pose& s : symmetries) {
    const glm::dmat3 R = g.R * s.R;
    const glm::dvec3 t = g.R * s.t + g.t;
    double worst = 0;
    for (const glm::dvec3& p : points) {
      worst = std::max(worst, distance(e.R * p + e.t, R * p + t));
      if (worst >= best) break;
    }
    best = std::min(best, worst);
  }
  return best;
}

}  // namespace

double ModelPoints::mssd_error(const Pose& e, const Pose& g) const {
  return max_symmetric_distance(points_, symmetries_, e, g, [](const glm::dvec3& a, const glm::dvec3& b) {
    return glm::distance(a, b);
  });
}

double ModelPoints::mspd_error(const Pose& e, const Pose& g, const Intrinsics& K) const {
  return max_symmetric_distance(points_, symmetries_, e, g, [&K](const glm::dvec3& a, const glm::dvec3& b) {
    return glm::distance(project(K, a), project(K, b));
  });
}

double ModelPoints::adds_error(const Pose& e, const Pose& g) const {
  // The nearest estimate-posed point to a truth-posed point q is, in the estimate's object frame,
  // the nearest model point to R_e^T (q - t_e); rigid motions keep the distance.
  const glm::dmat3 Ret = glm::transpose(e.R);
  double sum = 0;
  for (const glm::dvec3& p : points_) {
    const glm::dvec3 q = Ret * (g.R * p + g.t - e.t);
    const double query[3] = {q.x, q.y, q.z};
    uint32_t index = 0;  // nanoflann 1.4's default index type
    double distance_sq = 0;
    tree_->index.knnSearch(query, 1, &index, &distance_sq);
    sum += std::sqrt(distance_sq);
  }
  return sum / double(points_.size());
}

PoseErrors pose_errors(const ModelPoints& model, const Pose& e, const Pose& g, const Intrinsics& K) {
  PoseErrors out;
  out.add_mm = add_error(model.points(), e, g);
  out.adds_mm = model.adds_error(e, g);
  out.proj2d_px = proj2d_error(model.points(), e, g, K);
  out.mssd_mm = model.mssd_error(e, g);
  out.mspd_px = model.mspd_error(e, g, K);
  out.rotation_deg = rotation_error_deg(e.R, g.R);
  out.translation_mm = translation_error_mm(e.t, g.t);
  out.axis_mm = glm::abs(e.t - g.t);
  // An estimate at t = 0 (how some methods write a missed detection: identity rotation, t = 0)
  // has no viewpoint; it is scored as BOP scores it, a wrong estimate: its angles as far off as
  // angles go.
  if (!(glm::length(e.t) > 0)) {
    out.angles_deg = {180.0, 180.0, 180.0};
    return out;
  }
  const Viewpoint ve = viewpoint(e), vg = viewpoint(g);
  out.angles_deg = {angle_difference(ve.azimuth, vg.azimuth), std::abs(ve.elevation - vg.elevation),
                    angle_difference(ve.in_plane, vg.in_plane)};
  return out;
}

std::vector<int> linemod_symmetric_objects() { return {3, 7, 10, 11}; }

}  // namespace posefree
