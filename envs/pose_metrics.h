// Pose errors as the BOP toolkit defines them (its pose_error.py; docs/cli.md, "posefree eval"), over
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

// The symmetry transformations of an object as BOP's MSSD and MSPD use them (bop_toolkit's
// misc.get_symmetry_transformations): the identity and each discrete symmetry, each combined with
// every rotation of each continuous symmetry in steps of 2 pi / ceil(pi / max_step) (the model
// point farthest from the axis then moves at most about max_step x diameter per step; BOP19: 0.01).
std::vector<Pose> symmetry_transformations(const BopObjectInfo& object, double max_step = 0.01);

// The model points of one object, with its symmetry transformations and a k-d tree for ADD-S's
// nearest neighbours.
class ModelPoints {
 public:
  // `symmetries`: symmetry_transformations() of the object; the default is the identity alone.
  explicit ModelPoints(std::vector<glm::dvec3> points, std::vector<Pose> symmetries = {Pose{}});
  ~ModelPoints();
  ModelPoints(ModelPoints&&) noexcept;
  // The vertices of models_eval/ when the dataset has it (BOP's evaluation models, sampled
  // evenly), else of the model itself; the symmetries of models_info.json.
  static ModelPoints of(const BopObjectInfo& object);

  std::span<const glm::dvec3> points() const { return points_; }
  std::span<const Pose> symmetries() const { return symmetries_; }
  // ADD-S (BOP's ADI): for each point under the ground truth, the distance to the nearest point
  // under the estimate, averaged.
  double adds_error(const Pose& estimate, const Pose& truth) const;
  // MSSD (BOP19): over the symmetries S, the least of the largest distance between a point under
  // the estimate and under the ground truth composed with S (R_g S_R, R_g S_t + t_g). mm.
  double mssd_error(const Pose& estimate, const Pose& truth) const;
  // MSPD (BOP19): as MSSD with the distances between the points' projections. Pixels.
  double mspd_error(const Pose& estimate, const Pose& truth, const Intrinsics& K) const;

 private:
  struct Tree;
  std::vector<glm::dvec3> points_;
  std::vector<Pose> symmetries_;
  std::unique_ptr<Tree> tree_;
};

// Every error of one estimate. Translation axes are camera x, y, z.
struct PoseErrors {
  double add_mm = 0;        // ADD
  double adds_mm = 0;       // ADD-S
  double proj2d_px = 0;     // Proj.2D
  double mssd_mm = 0;       // MSSD (BOP19)
  double mspd_px = 0;       // MSPD (BOP19), in the image's pixels (BOP scales it to a 640 px width)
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
