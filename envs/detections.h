// BOP / COCO detections files: the 2D detections (box, score, optional mask) that a pose
// estimator starts from, as the BOP 2022-2024 default detections, CNOS and Mask R-CNN exports
// write them. A file is a JSON list, one detection an entry:
//   {"scene_id": 48, "image_id": 1, "category_id": 5, "score": 0.97,
//    "bbox": [240.3, 180.0, 61.5, 72.25], "time": 0.183,
//    "segmentation": {"size": [480, 640], "counts": "g]d41m>..."}}
// category_id is the BOP obj_id; bbox is [x, y, width, height] in pixels (fractions allowed);
// "segmentation" (optional) is a COCO RLE of the visible part (envs/coco_rle.h), compressed or
// not; "time" (optional) is the detector's seconds for the image. Other keys are ignored.
#pragma once

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <vector>

#include "engine/mask_stats.h"
#include "envs/coco_rle.h"

namespace posefree {

// Thrown for a detections file that is missing, not JSON or holds a malformed detection. The
// message starts with "FILE: " and, for one detection, "FILE: detection I: " (I its 0-based
// position in the list), and names the problem.
struct DetectionsError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Detection {
  int scene_id = 0, im_id = 0, obj_id = 0;  // all >= 0; obj_id is the file's category_id
  double score = 0;                         // finite, >= 0
  // The file's box rounded outward to whole pixels (BOP's [x, x + width) convention):
  // x = floor(x), x + width = ceil(x + w), the same for y. May reach outside the image (a
  // detector's box need not be clipped) and may be empty.
  BoundingBox box;
  std::optional<CocoRle> mask;  // the visible part, when the file has a segmentation
  double time_s = -1;           // seconds; -1 if the file does not say
  int index = 0;                // 0-based position in the file, for messages
};

// Reads a detections file. Ids must be non-negative integers, score finite and non-negative,
// the box's width and height non-negative (zero-size boxes are kept: the caller decides), "time"
// non-negative or -1 (unknown, as BOP results write it), and a segmentation an RLE whose counts
// add up to its size; `null` for "segmentation" or "time" is read as absent. Whether a
// segmentation's size is its image's is for the caller (detection_mask checks). Throws
// DetectionsError at the first problem.
std::vector<Detection> read_detections(const std::filesystem::path& path);

// The detection's visible part as width * height row-major bytes, 255 inside: its decoded RLE,
// or without one its box, clipped to the image. Throws std::invalid_argument naming the
// detection (scene, image, index) when its RLE is not height x width, or the size is not
// positive.
std::vector<uint8_t> detection_mask(const Detection& detection, int width, int height);

}  // namespace posefree
