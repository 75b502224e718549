// DeepIM's disentangled relative pose update (docs/environment.md) and the PFRL actions that
// produce it: 13 discrete rotation and 13 discrete translation operations, or a continuous
// quaternion and translation.
//
// Poses are object-to-camera (engine/geometry.h): OpenCV camera (x right, y down, z forward), mm.
// The update is disentangled:
//   - rotation about the object's origin with camera-frame axes: R_new = R_delta * R_old, and t
//     is not rotated;
//   - translation in image-plane and log-depth terms, independent of the object's size:
//       z_new = z_old / exp(v_z)
//       x_new = z_new (v_x + x_old / z_old),  y_new = z_new (v_y + y_old / z_old)
//     so the object's origin projects fx * v_x, fy * v_y pixels further along u, v, and the image
//     of the object scales by exp(v_z) (v_z > 0 brings it closer).
#pragma once

#include <utility>
#include <vector>

#include "engine/geometry.h"

#include <glm/glm.hpp>

namespace posefree {

// A relative pose change in DeepIM's disentangled form.
struct PoseDelta {
  glm::dmat3 R_delta{1.0};  // camera-frame rotation about the object's origin
  glm::dvec3 v{0.0};        // (v_x, v_y): change of (x/z, y/z); v_z = ln(z_old / z_new)
};

//   R_new = R_delta R_old
//   z_new = z_old / exp(v_z);  (x, y)_new = z_new ((v_x, v_y) + (x, y)_old / z_old)
// Throws std::invalid_argument when the pose or the delta is not finite, z_old <= 0, or the
// result is not finite with z_new > 0 (exp(v_z) overflowing).
Pose apply_delta(const Pose& pose, const PoseDelta& delta);

// The delta with apply_delta(from, delta) == to:
//   R_delta = R_to R_from^T;  v_x = x_to/z_to - x_from/z_from, v_y likewise;
//   v_z = ln(z_from/z_to).
// Throws std::invalid_argument when either pose is not finite or has z <= 0.
PoseDelta delta_between(const Pose& from, const Pose& to);

// ---- Discrete actions -------------------------------------------------------------------------
//
// Two categorical heads of 13 operations each: one rotation index and one translation index per
// step. index = 1 + 4 * axis + 2 * sign + size, axis x/y/z = 0/1/2, sign +/- = 0/1,
// size small/large = 0/1:
//
//   index | axis | sign | size  | rotation op (R_delta)          | translation op (v)
//   ------+------+------+-------+--------------------------------+-------------------------------
//     0   |  -   |  -   |  -    | identity                       | v = 0
//     1   |  x   |  +   | small | +rotation_small_deg about x    | v_x = +translation_small_px / fx
//     2   |  x   |  +   | large | +rotation_large_deg about x    | v_x = +translation_large_px / fx
//     3   |  x   |  -   | small | -rotation_small_deg about x    | v_x = -translation_small_px / fx
//     4   |  x   |  -   | large | -rotation_large_deg about x    | v_x = -translation_large_px / fx
//     5   |  y   |  +   | small | +rotation_small_deg about y    | v_y = +translation_small_px / fy
//     6   |  y   |  +   | large | +rotation_large_deg about y    | v_y = +translation_large_px / fy
//     7   |  y   |  -   | small | -rotation_small_deg about y    | v_y = -translation_small_px / fy
//     8   |  y   |  -   | large | -rotation_large_deg about y    | v_y = -translation_large_px / fy
//     9   |  z   |  +   | small | +rotation_small_deg about z    | v_z = +depth_small_log
//    10   |  z   |  +   | large | +rotation_large_deg about z    | v_z = +depth_large_log
//    11   |  z   |  -   | small | -rotation_small_deg about z    | v_z = -depth_small_log
//    12   |  z   |  -   | large | -rotation_large_deg about z    | v_z = -depth_large_log
//
// Signs: a rotation is right-handed about the camera axis (+x turns y towards z). A translation
// sign is the sign of the v component: +x moves the object's projection right by that many
// pixels, +y moves it down, +z brings the object closer (z_new = z_old exp(-step), its image grows
// by exp(step)). Pixels are those of the full camera image (its fx, fy), not of the zoomed crop,
// so a step is the same 3D move whatever the zoom. Every other component of the delta is zero.
inline constexpr int kNumDiscreteActions = 13;  // per head: no-op + 3 axes x 2 signs x 2 sizes

// Step sizes of the discrete actions. The defaults are sized for the paper's initial-pose noise
// (sd 15 deg per rotation axis, redrawn above 45 deg; sd (20, 20, 50) mm at about 1 m, LINEMOD
// f about 572 px) and 50-step training episodes, with one rotation and one translation op per
// step running in parallel:
//   - rotation: 1 sd (15 deg) on one axis is 3 large steps; the worst allowed start, 45 deg on all
//     three axes, is 27 large + a few small steps, inside 50. The small step leaves at most
//     0.5 deg per axis: under 1 mm of surface motion at 100 mm from the origin, and an outline
//     shift of under half a pixel for a 60 px object, so IoU 0.98 stays reachable.
//   - x/y: 20 mm at 1 m is about 11 px, 2-3 large steps; 2 sd on x and y is about 10 large steps
//     in all. The small step leaves at most 0.5 px (about 1 mm at 1 m), well inside Proj.2D@5px
//     and IoU 0.98 for a 60 px object.
//   - z: 50 mm at 1 m is ln(1000/950) = 0.051, one large step; the small step leaves at most
//     0.5 % of the depth (5 mm at 1 m, half of ADD@0.1d for the smallest LINEMOD object), an
//     image-scale error of 0.5 %, about 1 % of IoU.
//   A 1 : 5 small : large ratio lets any residual shrink to half a small step in about
//   |error| / large + 2 steps of its axis.
struct DiscreteActionConfig {
  double rotation_small_deg = 1.0;    // small rotation step, degrees about the camera axis
  double rotation_large_deg = 5.0;    // large rotation step, degrees
  double translation_small_px = 1.0;  // small x/y step: motion of the origin's projection, pixels
  double translation_large_px = 5.0;  // large x/y step, pixels
  double depth_small_log = 0.01;      // small z step: |v_z| = |ln(z_old / z_new)|, about 1 % depth
  double depth_large_log = 0.05;      // large z step, |v_z|, about 5 % of the depth
};

// The delta of one rotation op and one translation op (table above), both in [0, 13):
//   R_delta = rotation(axis_r, sign_r * angle);  v = sign_t * step * e_axis_t, with the x/y step
//   in pixels divided by fx or fy. fx, fy: focal lengths of the full image, pixels.
// Throws std::invalid_argument for an index outside [0, 13), fx or fy not finite and > 0, or a
// config step that is not finite and > 0.
PoseDelta discrete_delta(int rotation_action, int translation_action,
                         const DiscreteActionConfig& config, double fx, double fy);

// Candidate moves of a step: every (rotation, translation) pair (168), or with `joint` false only
// pairs where one op is the no-op (24); the no-op pair (0, 0) itself excluded. Rotation-major.
std::vector<std::pair<int, int>> discrete_candidates(bool joint);

// The op of the same axis and size with the opposite sign (0 -> 0):
// apply_delta(apply_delta(p, a), inverse(a)) == p to rounding. Throws for an index outside [0, 13).
int inverse_rotation_action(int action);
int inverse_translation_action(int action);

// ---- Continuous actions -----------------------------------------------------------------------

// R_delta = the rotation of quaternion / |quaternion|, quaternion = (w, x, y, z);
// translation = (du, dv, v_z) in the units of the discrete steps: du, dv the pixels the object's
// origin moves along u, v in the full image, v_z = ln(z_old / z_new); v = (du / fx, dv / fy, v_z).
// Throws std::invalid_argument for a zero or non-finite quaternion, a non-finite translation, or
// fx, fy not finite and > 0.
PoseDelta continuous_delta(const glm::dvec4& quaternion, const glm::dvec3& translation, double fx,
                           double fy);

}  // namespace posefree
