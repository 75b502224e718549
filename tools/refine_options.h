// What `posefree refine` is asked to do: its command-line options (tools/cmd_refine.cpp declares
// them and their defaults for --help).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "envs/detection_targets.h"
#include "envs/search_refiner.h"

namespace posefree::cli {

struct RefineOptions {
  std::string method = "search";
  std::filesystem::path checkpoint;  // --method policy
  std::filesystem::path dataset;
  std::string split = "test";
  std::vector<int> objects;
  double min_visib = 0.0;
  std::string init = "noise";  // "noise" or a BOP results CSV
  uint64_t seed = 0;
  std::filesystem::path out;
  size_t max_poses = 0;  // 0: all
  std::filesystem::path trajectory_dir;  // step_XXX.csv per step when set
  std::filesystem::path summary;         // the printed table as JSON, when set
  std::filesystem::path heldout_of;      // a checkpoint: refine only the frames its run held out
  std::string target = "auto";  // render with ground truth (and no --masks), else mask_visib
  std::filesystem::path masks;   // instance masks DIR/SCENE/IMAGE_K.png, matched by box
  std::filesystem::path detections;  // BOP/COCO detections JSON: targets and occluders
  DetectionTargetConfig detection;
  double accept_margin = 0.05;  // --detections: the score gain a refined pose needs over its start
  // The search's start prior; default none, and kDetectionPrior with --detections.
  std::optional<double> prior_degree, prior_pixel, prior_depth;
  std::optional<double> centring_weight;  // the search's sigma_C; default 1, 0 with --detections
  std::string score = "auto";  // the search's score: reward, visible (coverage); auto: visible with --detections
  std::string box = "target";  // --method policy: the state's box channel
  std::string keep = "last";    // --method policy: last or best-iou pose of the trajectory
  std::string candidates = "joint";
  std::string lod = "auto";
  std::string device;
  SearchConfig search;
  size_t batch_images = 64;  // images refined together; 0: all in one batch
  bool resume = false;
  int nproc = 1;  // local data-parallel ranks to start (tools/rank_launch.h)
};

}  // namespace posefree::cli
