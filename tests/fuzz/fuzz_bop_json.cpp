// The JSON files of a BOP dataset, as BopDataset::open reads them (envs/bop_dataset.h). The
// harness keeps a valid one-scene dataset in its scratch folder and replaces one of its files,
// FUZZ_BOP_FILE (for example "test/000001/scene_gt.json"), by the input; one target per file.
#include <fstream>
#include <string>
#include <vector>

#include "engine/image_io.h"
#include "envs/annotation_split.h"
#include "envs/bop_dataset.h"
#include "tests/fuzz/fuzz_input.h"

#ifndef FUZZ_BOP_FILE
#error "define FUZZ_BOP_FILE (tests/fuzz/CMakeLists.txt)"
#endif

namespace {

namespace fs = std::filesystem;

// The valid dataset (the seed corpus holds these files and richer variants).
const fs::path& dataset_root() {
  static const fs::path root = [] {
    const fs::path r = posefree::fuzz::scratch_dir() / "dataset";
    const auto write = [&](const std::string& relative, const std::string& text) {
      fs::create_directories((r / relative).parent_path());
      std::ofstream(r / relative) << text;
    };
    write("models/models_info.json",
          R"({"1": {"diameter": 100, "min_x": -1, "min_y": -2, "min_z": -3, "size_x": 2, "size_y": 4,)"
          R"( "size_z": 6, "symmetries_discrete": [[-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]]}})");
    write("models/obj_000001.ply", "ply\n");  // the reader only checks that it exists
    write("camera.json", R"({"cx": 2, "cy": 1.5, "depth_scale": 1, "fx": 500, "fy": 500, "height": 3, "width": 4})");
    write("test/000001/scene_gt.json",
          R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 500], "obj_id": 1}]})");
    write("test/000001/scene_camera.json",
          R"({"0": {"cam_K": [500, 0, 2, 0, 500, 1.5, 0, 0, 1], "depth_scale": 0.1}})");
    write("test/000001/scene_gt_info.json",
          R"({"0": [{"bbox_obj": [0, 0, 4, 3], "bbox_visib": [1, 1, 2, 2], "visib_fract": 0.5}]})");
    write("test/000001/mask_visib/000000_000000.png", "");
    const std::vector<uint8_t> rgb(4 * 3 * 3, 128);
    fs::create_directories(r / "test/000001/rgb");
    posefree::write_png(r / "test/000001/rgb/000000.png", rgb, 4, 3, 3);
    return r;
  }();
  return root;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fs::path root = dataset_root();
  posefree::fuzz::write_input("dataset/" FUZZ_BOP_FILE, data, size);
  return posefree::fuzz::parse_one([&] {
    const posefree::BopDataset dataset = posefree::BopDataset::open({.root = root, .min_visib_fract = 0.1});
    // What training and refine do next: look the annotations' images up and split them.
    const auto annotations = dataset.annotations();
    for (const posefree::BopAnnotation* a : annotations) (void)dataset.image_of(*a);
    (void)posefree::split_annotations(annotations, {});
  });
}
