// A segmentation's detections (envs/detections.h) as the targets of refinement, for data whose
// instances are estimates (BopDataset::open_estimates: nothing here reads a ground truth). Each
// estimate is matched to a detection of its own class by the overlap of its projected model box
// with the detection's box, and is refined against that detection's visible-part mask; the other
// detections of its image, of any class (a detector's classes without a mesh included), are
// where it may be hidden, so that its score does not reward a pose that shrinks into the
// visible part of an occluded object (TargetRequest::ignore, envs/mask_scorer.h).
#pragma once

#include <map>
#include <span>
#include <string>
#include <vector>

#include "envs/bop_dataset.h"
#include "envs/detections.h"

namespace posefree {

struct DetectionTargetConfig {
  double min_score = 0.5;           // detections below this are no target
  double occluder_min_score = 0.5;  // nor a region that may hide another object
  // A segmentation's outline is a few pixels off the object's, and more often inside it than out
  // (Mask R-CNN pastes 28 x 28 masks; thin parts get lost): rendered pixels in a band this wide
  // outside the mask's outline, as a fraction of the mask's box (its longer side; at least one
  // pixel; 0: none), count as neither in nor out (they join the ignore region), so that a pose is
  // not pulled in to fit a mask drawn a little small.
  double edge_band = 0.04;
};

// Why an estimate has no target.
enum class NoTarget {
  kNone,           // it has one
  kNoDetection,    // no detection of its class in its image (at min_score)
  kNoOverlap,      // its class's detections do not overlap its projected box
  // Its detection is a box without a segmentation: a box says where the object is, not where its
  // outline runs, and scoring a silhouette against a filled box would pull the pose to fill it.
  kBoxOnly,
};
std::string to_string(NoTarget reason);

class DetectionTargets {
 public:
  // Matches every annotation of `dataset` (estimates, each image's in order of score) to the
  // detections of its (scene, image) and class with a score of at least config.min_score and a
  // mask that is not empty:
  // envs/instance_masks.h's match_boxes, so each takes the best-overlapping detection no
  // higher-scoring estimate took (a second estimate of one instance, once every detection is
  // taken, the best-overlapping of all). `source` names the detections in messages (their file).
  // Throws DetectionsError for a segmentation whose size is not its image's.
  DetectionTargets(const BopDataset& dataset, std::vector<Detection> detections,
                   const DetectionTargetConfig& config = {}, std::string source = "detections");

  // The detection matched to `annotation` (one of the dataset's), or null where there is none;
  // reason() says whether it can be refined against (kNone) and why not.
  const Detection* detection_of(const BopAnnotation& annotation) const;
  NoTarget reason(const BopAnnotation& annotation) const;

  // The annotation's target (its detection's mask) and where it may be hidden (the union of the
  // masks of its image's other detections at occluder_min_score and the edge band around the
  // mask, less the target), both
  // row-major width x height bytes of its image. Throws std::invalid_argument for an annotation
  // whose reason() is not kNone, or a mask of another size than the image's. A box-only
  // detection hides its filled box.
  struct Masks {
    std::vector<uint8_t> target, ignore;
  };
  Masks masks_of(const BopAnnotation& annotation, int width, int height) const;
  // The same with the image's occluders_of given, so that an image of several estimates decodes
  // its detections once.
  Masks masks_of(const BopAnnotation& annotation, std::span<const uint8_t> occluders, int width, int height) const;
  // The union of the masks of an image's detections at occluder_min_score (box-only ones as
  // their filled boxes), width x height bytes.
  std::vector<uint8_t> occluders_of(int scene_id, int im_id, int width, int height) const;

  const std::vector<Detection>& detections() const { return detections_; }
  const std::string& source() const { return source_; }

 private:
  struct Match {
    const BopAnnotation* annotation = nullptr;
    int detection = -1;
    NoTarget reason = NoTarget::kNoDetection;
  };
  const Match& match_of(const BopAnnotation& annotation) const;

  std::vector<Detection> detections_;
  DetectionTargetConfig config_;
  std::string source_;
  std::vector<Match> matches_;  // sorted by annotation address, for lookup
  std::map<std::pair<int, int>, std::vector<int>> by_image_;  // (scene, image) -> its detections
};

}  // namespace posefree
