// Initial poses for training: the ground truth plus the paper's noise (docs/environment.md):
// a rotation about the object's origin with Gaussian angles about the camera's x, y and z axes
// (sd 15 degrees, redrawn while any exceeds 45 degrees) and a Gaussian translation offset with
// sd (20, 20, 50) mm in camera x, y, z.
#pragma once

#include <random>

#include "engine/geometry.h"

namespace posefree {

struct InitNoiseConfig {
  double rotation_sd_deg = 15.0;                   // sd of each rotation angle (paper: 15)
  double rotation_max_deg = 45.0;                  // redraw while any |angle| exceeds it (paper: 45)
  glm::dvec3 translation_sd_mm{20.0, 20.0, 50.0};  // sd of the camera-frame offset (paper)
};

// Angles (degrees) about camera x, y, z: each ~ N(0, sd), all redrawn while any |angle| > max.
// Throws like perturb_pose.
glm::dvec3 sample_rotation_noise_deg(std::mt19937_64& rng, const InitNoiseConfig& config);

// R = Rz(z) Ry(y) Rx(x) of camera-frame angles in degrees.
glm::dmat3 rotation_from_angles_deg(const glm::dvec3& angles_deg);

// gt with R = R_noise * R_gt (camera axes, about the object's origin) and t = t_gt + offset;
// R_gt is first made exactly orthonormal (nearest_rotation), as real ground truth is not quite.
// Throws std::invalid_argument for a negative sd, or a maximum below half the rotation sd (the
// redrawing could then run for very long).
Pose perturb_pose(const Pose& gt, const InitNoiseConfig& config, std::mt19937_64& rng);

}  // namespace posefree
