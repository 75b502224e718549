// Accuracy of pose estimates against a BOP dataset's ground truth, the way the paper and the BOP
// benchmark report it: ADD(-S) at 0.02 / 0.05 / 0.1 of the diameter, Proj.2D at 2 / 5 / 10 px,
// mean rotation and translation errors, and per-axis errors and accuracies (PFRL's supplementary
// table: x, y, z in cm; azimuth, elevation, in-plane in degrees). An estimate is correct when
// its error is strictly below the threshold (BOP: e < theta).
#pragma once

#include <array>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "envs/episode_source.h"
#include "envs/pose_metrics.h"
#include "envs/vsd.h"

namespace posefree {

struct EvalConfig {
  std::set<int> symmetric;  // objects scored with ADD-S instead of ADD; see linemod_symmetric_objects()
  double axis_threshold_mm = 10.0;    // per-axis translation accuracy: error < 1 cm
  double angle_threshold_deg = 5.0;   // per-axis angle accuracy: error < 5 degrees
};

inline constexpr double kAddFractions[3] = {0.02, 0.05, 0.1};  // of the diameter
inline constexpr double kProj2dPixels[3] = {2.0, 5.0, 10.0};
// BOP19's thresholds (bop_toolkit's scripts/eval_bop19_pose.py): MSSD below 0.05, 0.10, ..., 0.50
// of the diameter; MSPD below 5, 10, ..., 50 px at an image width of 640 (the error is scaled by
// 640 / width first). Each average recall is the mean of the recalls at its ten thresholds.
inline constexpr int kBop19Thresholds = 10;
inline double bop19_mssd_threshold(int k) { return 0.05 + k * 0.05; }  // as numpy's arange(0.05, 0.51, 0.05)
inline double bop19_mspd_threshold_px(int k) { return 5.0 + k * 5.0; }
static_assert(kVsdTaus == kBop19Thresholds);  // VSD: ten taus x the same ten thresholds (envs/vsd.h)

// The errors of one estimate against its annotation.
struct EstimateErrors {
  const BopAnnotation* annotation = nullptr;
  Pose estimate;
  PoseErrors errors;
  double add_or_adds_mm = 0;  // ADD-S for symmetric objects, else ADD
  double diameter_mm = 0;
  int image_width = 0;  // px, for MSPD's scaling to BOP's 640
  std::optional<std::array<double, kVsdTaus>> vsd;  // at the ten taus; add_vsd_errors fills it
};

// Accuracies in percent, mean errors in the units named.
struct Accuracy {
  int n = 0;
  double add[3] = {0, 0, 0};     // ADD(-S) < 0.02 d, 0.05 d, 0.1 d
  double proj2d[3] = {0, 0, 0};  // Proj.2D < 2, 5, 10 px
  double rotation_deg = 0, translation_mm = 0;  // means
  double axis_cm[3] = {0, 0, 0};      // mean |error| along camera x, y, z (cm)
  double angle_deg[3] = {0, 0, 0};    // mean |error| of azimuth, elevation, in-plane (degrees)
  double axis_acc[3] = {0, 0, 0};     // % with axis error < axis_threshold_mm
  double angle_acc[3] = {0, 0, 0};    // % with angle error < angle_threshold_deg
  // BOP19 average recalls as the BOP toolkit reports them, fractions in [0, 1], over these n
  // estimates: AR_VSD (the recall averaged over the ten taus and the ten thresholds; only when
  // every estimate has its VSD errors, which need the test images' depth maps), AR_MSSD,
  // AR_MSPD, and AR, the mean of the three (of the two without VSD).
  // The recalls' denominator: n, or with BOP's test targets (envs/bop_targets.h) the target
  // instances, so that an instance without an estimate counts as missed, as BOP counts it.
  int targets = 0;
  std::optional<double> ar_vsd;
  double ar_mssd = 0, ar_mspd = 0, ar = 0;
};

// Errors of every estimate (one EpisodeStart per estimate: its annotation and the pose to judge).
// Model points come from models_eval when the dataset has it.
std::vector<EstimateErrors> evaluate_estimates(const BopDataset& dataset,
                                               std::span<const EpisodeStart> estimates,
                                               const EvalConfig& config);

// Fills each estimate's VSD errors: both poses rendered by the engine (the full meshes) at its
// image's camera and compared with the image's depth map (envs/vsd.h). Throws
// std::invalid_argument naming an image without a depth map; see images_have_depth.
void add_vsd_errors(vulkan::Context& ctx, const BopDataset& dataset, std::span<EstimateErrors> errors);
// Whether every estimate's image has a depth map (VSD can be computed).
bool images_have_depth(const BopDataset& dataset, std::span<const EstimateErrors> errors);

// `targets` < 0: the recalls are over the n estimates; else over that many target instances
// (at least n).
Accuracy summarize(std::span<const EstimateErrors> errors, const EvalConfig& config, int targets = -1);

// Per object (by obj_id) and over all estimates.
struct AccuracyReport {
  std::map<int, Accuracy> objects;
  Accuracy all;
};
// With `targets` (obj_id -> target instances, BOP's test targets), every object of it gets a row
// and the recalls are over its instances; without, over the estimates.
AccuracyReport report(std::span<const EstimateErrors> errors, const EvalConfig& config,
                      const std::map<int, int>* targets = nullptr);

// {"n": .., "add_0.02d": .., "add_0.05d": .., "add_0.1d": .., "proj2d_2px": .., "proj2d_5px": ..,
//  "proj2d_10px": .., "rotation_error_deg": .., "translation_error_mm": .., "x_error_cm": ..,
//  "y_error_cm", "z_error_cm", "azimuth_error_deg", "elevation_error_deg", "inplane_error_deg",
//  "x_acc", "y_acc", "z_acc", "azimuth_acc", "elevation_acc", "inplane_acc", "ar", "ar_mssd",
//  "ar_mspd", "ar_vsd" (null: not computed), "targets"}
nlohmann::json to_json(const Accuracy& accuracy);
// {"all": {...}, "objects": {"1": {...}, ...}}
nlohmann::json to_json(const AccuracyReport& report);

}  // namespace posefree
