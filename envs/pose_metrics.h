// Pose errors as the BOP toolkit defines them (its pose_error.py; README, "posefree eval"), over
// model points in mm, and the per-axis errors of PFRL's supplementary table.
#pragma once

#include <memory>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "engine/geometry.h"
#include "envs/bop_dataset.h"

namespace posefree {

// ADD: mean distance between each model point under the estimate and under the ground truth.
double add_error(std::span<const glm::dvec3> points, const Pose& estimate, const Pose& truth);
// Proj.2D: mean pixel distance between the projections of the model points under both poses.
double proj2d_error(std::span<const glm::dvec3> points, const Pose& estimate, const Pose& truth,
                    const Intrinsics& K);
// acos((trace(R_e R_g^T) - 1) / 2) in degrees, the argument clamped to [-1, 1].
double rotation_error_deg(const glm::dmat3& estimate, const glm::dmat3& truth);
// ||t_e - t_g|| in mm.
double translation_error_mm(const glm::dvec3& estimate, const glm::dvec3& truth);

// The viewpoint of a pose: azimuth and elevation of the camera centre seen from the object's
// origin in the object's frame (azimuth = atan2(y, x) about the object's z axis, elevation above
// its xy plane), and the in-plane rotation of the object in the image about the line of sight,
// measured from the look-at frame whose x axis is horizontal (perpendicular to the object's z
// axis): R_new = Rz(a) R turns it by +a. Degrees.
struct Viewpoint {
  double azimuth = 0, elevation = 0, in_plane = 0;
};
Viewpoint viewpoint(const Pose& pose);

// The model points of one object with a k-d tree for ADD-S's nearest neighbours.
class ModelPoints {
 public:
  explicit ModelPoints(std::vector<glm::dvec3> points);
  ~ModelPoints();
  ModelPoints(ModelPoints&&) noexcept;
  // The vertices of models_eval/ when the dataset has it (BOP's evaluation models, sampled
  // evenly), else of the model itself.
  static ModelPoints of(const BopObjectInfo& object);

  std::span<const glm::dvec3> points() const { return points_; }
  // ADD-S (BOP's ADI): for each point under the ground truth, the distance to the nearest point
  // under the estimate, averaged.
  double adds_error(const Pose& estimate, const Pose& truth) const;

 private:
  struct Tree;
  std::vector<glm::dvec3> points_;
  std::unique_ptr<Tree> tree_;
};

// Every error of one estimate. Translation axes are camera x, y, z.
struct PoseErrors {
  double add_mm = 0;        // ADD
  double adds_mm = 0;       // ADD-S
  double proj2d_px = 0;     // Proj.2D
  double rotation_deg = 0;  // geodesic rotation error
  double translation_mm = 0;
  glm::dvec3 axis_mm{0.0};  // |t_e - t_g| per camera axis
  Viewpoint angles_deg;     // |difference| of azimuth (wrapped), elevation, in-plane (wrapped)
};
PoseErrors pose_errors(const ModelPoints& model, const Pose& estimate, const Pose& truth,
                       const Intrinsics& K);

// LINEMOD's objects with a symmetry that ADD-S is used for: bowl 3, cup 7, eggbox 10, glue 11.
std::vector<int> linemod_symmetric_objects();

}  // namespace posefree
