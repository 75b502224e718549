// POSES.json: a camera, an image size, an optional target pose and a list of hypotheses, in
// BOP naming (row-major cam_R_m2c, cam_t_m2c in mm, cam_K row-major):
//   {"cam_K": [9], "width": W, "height": H,
//    "target": {"cam_R_m2c": [9], "cam_t_m2c": [3]},            (optional)
//    "hypotheses": [{"cam_R_m2c": [9], "cam_t_m2c": [3]}, ...]}
#pragma once

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <vector>

#include "engine/geometry.h"

namespace posefree {

struct PosesFileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct PosesFile {
  Intrinsics K;
  int width = 0, height = 0;
  std::optional<Pose> target;
  std::vector<Pose> hypotheses;
};

// Throws PosesFileError naming the file and the offending field (missing key, wrong length,
// non-numeric or non-finite value, R not a rotation, empty hypothesis list).
PosesFile read_poses_file(const std::filesystem::path& path);
void write_poses_file(const std::filesystem::path& path, const PosesFile& poses);

}  // namespace posefree
