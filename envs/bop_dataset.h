// Reader for datasets in the BOP format (bop.felk.cvut.cz): the object models with their
// models_info.json, and per scene the ground-truth poses (scene_gt.json), their visibility
// statistics (scene_gt_info.json, optional) and the cameras (scene_camera.json). It reads only
// the JSON files and checks which image and mask files exist; it decodes no image. A user's own
// frames, without ground truth, open with open_estimates: the instances are then the estimates
// of a detector or another method, and nothing reads scene_gt.json.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "engine/geometry.h"
#include "engine/mask_stats.h"
#include "envs/bop_results.h"

namespace posefree {

// Thrown for a dataset that is missing, malformed or inconsistent; the message names the file
// (and the scene, image and annotation where one is at fault) and what to do about it.
struct BopError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One object of models/models_info.json that has a mesh.
// A continuous rotational symmetry of a model: rotations of any angle about `axis` through the
// point `offset` (model frame, mm) leave its shape unchanged.
struct ContinuousSymmetry {
  glm::dvec3 axis{0.0, 0.0, 1.0};
  glm::dvec3 offset{0.0};
};

struct BopObjectInfo {
  int obj_id = 0;
  double diameter_mm = 0;            // largest distance between two model points
  glm::dvec3 min{0.0}, size{0.0};    // axis-aligned bounds of the model (mm): corner and extent
  std::filesystem::path model;       // models/obj_XXXXXX.ply
  std::filesystem::path model_eval;  // models_eval/obj_XXXXXX.ply; empty when absent
  // models_info.json's symmetries, as BOP's MSSD and MSPD use them: "symmetries_discrete" (rigid
  // transforms of the model frame that leave the shape unchanged, identity not listed) and
  // "symmetries_continuous". Empty for an object without symmetries.
  std::vector<Pose> symmetries_discrete;
  std::vector<ContinuousSymmetry> symmetries_continuous;
};

// One object instance in one image: a ground-truth annotation, or (BopDataset::open_estimates,
// data without ground truth) an estimate standing for the instance it is of.
struct BopAnnotation {
  int scene_id = 0, im_id = 0, obj_id = 0;
  int gt_index = 0;  // position in the image's scene_gt.json list: BOP names mask files by it
  Pose pose;         // object-to-camera, mm: the ground truth, or the estimate where there is none
  // False for an estimate of open_estimates: `pose` is then no ground truth, and whatever needs
  // one (rendered targets, accuracy, training starts) refuses the annotation.
  bool has_ground_truth = true;
  double score = 0;  // the estimate's score (open_estimates); 0 for ground truth
  BoundingBox bbox_obj, bbox_visib;  // from scene_gt_info.json; all zero when it is absent
  double visib_fract = -1;           // visible fraction of the silhouette; -1: no scene_gt_info
  std::filesystem::path mask, mask_visib;  // mask/, mask_visib/ PNGs; empty when absent
};

// One image with its camera and its kept annotations.
struct BopImage {
  int scene_id = 0, im_id = 0;
  Intrinsics K;                            // scene_camera.json cam_K
  double depth_scale = 1;                  // depth PNG value * depth_scale = mm
  std::filesystem::path rgb;               // rgb/XXXXXX.png or .jpg, whichever exists
  std::filesystem::path depth;             // depth/XXXXXX.png (16-bit, x depth_scale = mm); empty when absent
  int width = 0, height = 0;               // camera.json's, else read from the rgb file's header
  std::vector<BopAnnotation> annotations;  // the kept ones, in gt_index order; never empty
};

struct BopDatasetOptions {
  std::filesystem::path root;  // folder holding models/ and the split folders
  std::string split = "test";  // folder under root whose subfolders 000001, ... are the scenes
  std::vector<int> objects;    // object ids to keep; empty: every object that has a mesh
  double min_visib_fract = 0;  // keep annotations with visib_fract at or above this, in [0, 1]
};

// An opened dataset: the kept images and annotations, and the kept objects. Annotations of
// objects without a mesh are skipped with one logged warning per object. Images left with no
// kept annotation are dropped.
class BopDataset {
 public:
  // Reads and checks every JSON file of the split. Throws BopError for the dataset, and
  // std::invalid_argument for a min_visib_fract outside [0, 1].
  static BopDataset open(const BopDatasetOptions& options);
  // A split without ground truth (a user's own frames: rgb/ and scene_camera.json in each scene;
  // scene_gt.json and scene_gt_info.json are not read): one annotation per estimate of a kept
  // object, `has_ground_truth` false, with the estimate's pose and score, in file order within
  // each image; gt_index is its place in that order. Mask files are not attached (their names
  // are ground-truth indices): match_mask_files (envs/instance_masks.h) attaches them.
  // options.min_visib_fract must be 0 (visibility is ground truth). Throws BopError naming the
  // results line of an estimate whose image scene_camera.json does not list, and for no
  // estimate of a kept object.
  static BopDataset open_estimates(const BopDatasetOptions& options, std::span<const BopResult> estimates);

  // Sorted by (scene_id, im_id).
  const std::vector<BopImage>& images() const { return images_; }
  // The kept image (scene_id, im_id), or null (binary search over the sorted images).
  const BopImage* find_image(int scene_id, int im_id) const;
  // The image an annotation belongs to; throws BopError if it is not in this dataset.
  const BopImage& image_of(const BopAnnotation& annotation) const;
  // The kept objects (with a mesh, and in options.objects when that is given), by id.
  const std::map<int, BopObjectInfo>& objects() const { return objects_; }
  // Every kept annotation, ordered by (scene_id, im_id, gt_index). The pointers stay valid for
  // the life of this dataset, moves included, until merge().
  std::vector<const BopAnnotation*> annotations() const;
  // False when opened by open_estimates.
  bool has_ground_truth() const { return has_ground_truth_; }
  // The images, to attach what was found elsewhere to their annotations (their mask files:
  // envs/instance_masks.h). Adding or removing images or annotations is not allowed (pointers
  // from annotations() stay valid).
  std::vector<BopImage>& images_to_update() { return images_; }

  // Adds the images and objects of `other` (training on several datasets at once, e.g. real
  // frames and synthetic ones of the same objects). An object both hold keeps this dataset's
  // model. Throws BopError naming the first image (scene_id, im_id) that both hold. Invalidates
  // the pointers annotations() gave before.
  void merge(const BopDataset& other);

 private:
  std::vector<BopImage> images_;
  std::map<int, BopObjectInfo> objects_;
  bool has_ground_truth_ = true;
};

// Whether a split's scenes hold ground truth: true when any scene folder of ROOT/SPLIT has a
// scene_gt.json (BopDataset::open then needs it in every scene), false when none has (a user's
// own frames: BopDataset::open_estimates). Throws BopError when the split is no BOP split.
bool split_has_ground_truth(const std::filesystem::path& root, const std::string& split);

// A BOP object's mesh file name in models/ and models_eval/: obj_000001.ply.
std::string bop_model_file_name(int obj_id);

}  // namespace posefree
