// Camera and pose conventions shared by every part of posefree.
//
// Poses are object-to-camera (R, t): p_cam = R * p_obj + t, t in millimetres.
// The camera is OpenCV's pinhole: x right, y down, z forward; a point projects to
//   u = fx * X / Z + cx,  v = fy * Y / Z + cy
// where (u, v) = (i, j) is the *centre* of pixel column i, row j (OpenCV's convention).
// Raster code works in "edge" coordinates, where pixel i spans [i, i + 1): the centre of pixel
// (i, j) is at (i + 0.5, j + 0.5), i.e. x_edge = u + 0.5. Vulkan's framebuffer uses edge
// coordinates, so the renderer adds that half pixel and the CPU reference does the same.
#pragma once

#include <glm/glm.hpp>

#include <array>
#include <string>

namespace posefree {

// Object-to-camera rigid transform in millimetres. R is stored column-major (GLM);
// BOP files store it row-major: use pose_from_bop / pose_to_bop to convert.
struct Pose {
  glm::dmat3 R{1.0};
  glm::dvec3 t{0.0};
};

Pose pose_from_bop(const std::array<double, 9>& R_row_major, const std::array<double, 3>& t_mm);
std::array<double, 9> rotation_to_bop(const glm::dmat3& R);

// How far a rotation given as data may be from orthonormal with det +1 (largest entry of
// |R^T R - I|, and |det R - 1|). Real BOP ground truth is not exact: LM-O's is off by up to 0.014
// (the can and the driller), so a tighter default would reject real data; 0.05 still catches a
// scaled, sheared, reflected or garbled matrix. Values are used as given, as the BOP toolkit does.
inline constexpr double kRotationTolerance = 0.05;

// How far R is from a rotation: the largest entry of |R^T R - I| and |det R - 1| (NaN when an
// entry is not finite).
double rotation_deviation(const glm::dmat3& R);

// True when every entry is finite and R is a rotation (orthonormal, det +1) within `tol`.
bool is_valid_pose(const Pose& pose, double tol = kRotationTolerance);

// The rotation nearest to R (polar decomposition, by Newton's iteration R <- (R + R^-T) / 2),
// for rotations given as data that are close to orthonormal: real ground truth (above) becomes an
// exact rotation before it starts an episode, so every pose derived from it is one too. R must
// be invertible.
glm::dmat3 nearest_rotation(const glm::dmat3& R);

// Pinhole intrinsics in pixels, OpenCV convention (pixel centres at integer coordinates).
struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

Intrinsics intrinsics_from_K(const std::array<double, 9>& K_row_major);

// A rectangular window of a source image in edge coordinates (pixel i spans [i, i + 1)).
// The full image of size W x H is {0, 0, W, H}.
struct Window {
  double x = 0, y = 0, width = 0, height = 0;
};

// Intrinsics that render `window` of the image seen by `K` onto an out_w x out_h raster:
// the zoomed crop itself, not a full-size render cut down afterwards.
//   x_edge' = (x_edge - window.x) * out_w / window.width, with x_edge = u + 0.5.
Intrinsics crop_intrinsics(const Intrinsics& K, const Window& window, int out_w, int out_h);

// Camera-frame point -> OpenCV pixel coordinates (u, v). Z must be > 0.
glm::dvec2 project(const Intrinsics& K, const glm::dvec3& p_cam);

// Default near plane of the renderer and the CPU reference (mm). Geometry closer than this to
// the camera is clipped away; both implementations clip at exactly this plane.
inline constexpr float kDefaultNearMm = 10.0f;

// One pose hypothesis as the renderers consume it: the pose and the intrinsics of the raster
// it is drawn into (already including any crop window), and which mesh of the renderer's mesh
// table (engine/gpu_mesh_table.h) or of the CPU reference's mesh list it poses.
struct Hypothesis {
  Pose pose;
  Intrinsics K;
  int target = -1;  // index of the target mask this hypothesis is compared against; -1: none
  int mesh = 0;     // index of its mesh in the table; 0 for a one-mesh table
};

}  // namespace posefree
