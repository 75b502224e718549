// A scene without ground truth for the tests of data opened from estimates
// (BopDataset::open_estimates): one 64 x 48 image (fx = fy = 100, centre (32, 24)) with its rgb and
// scene_camera.json, and objects 1 and 2, 60 mm cubes, so that an estimate at x = +-100 mm,
// z = 500 mm projects to a 12 px square centred at u = 52 or 12.
#pragma once

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "engine/image_io.h"
#include "envs/bop_results.h"

namespace posefree::testing {

inline constexpr int kSceneWidth = 64, kSceneHeight = 48;

inline void write_text(const std::filesystem::path& root, const std::string& relative, const std::string& text) {
  std::filesystem::create_directories((root / relative).parent_path());
  std::ofstream(root / relative) << text;
}

inline void write_estimates_scene(const std::filesystem::path& root) {
  write_text(root, "models/models_info.json",
             R"({"1": {"diameter": 104, "min_x": -30, "min_y": -30, "min_z": -30, "size_x": 60, "size_y": 60, "size_z": 60},)"
             R"( "2": {"diameter": 104, "min_x": -30, "min_y": -30, "min_z": -30, "size_x": 60, "size_y": 60, "size_z": 60}})");
  write_text(root, "models/obj_000001.ply", "ply\n");  // only their existence matters to the reader
  write_text(root, "models/obj_000002.ply", "ply\n");
  write_text(root, "test/000001/scene_camera.json", R"({"0": {"cam_K": [100, 0, 32, 0, 100, 24, 0, 0, 1]}})");
  std::filesystem::create_directories(root / "test/000001/rgb");
  write_png(root / "test/000001/rgb/000000.png", std::vector<uint8_t>(kSceneWidth * kSceneHeight * 3, 90), kSceneWidth,
            kSceneHeight, 3);
}

// An estimate of scene 1, image 0 at (x, 0, 500) mm, unrotated; `line` as if read from a file.
inline BopResult scene_estimate(int line, int obj_id, double score, double x) {
  return {.scene_id = 1, .im_id = 0, .obj_id = obj_id, .score = score,
          .pose = {glm::dmat3(1.0), glm::dvec3(x, 0, 500)}, .line = line};
}

}  // namespace posefree::testing
