// Instance masks that no ground truth indexes: a user's segmentation (one PNG per instance) or
// BOP mask files on data without scene_gt.json, whose names (IMAGE_K.png) say nothing about which
// object or estimate they belong to. Each image's masks are matched to its annotations by the
// overlap of 2D boxes: a mask's box against the box of the annotation's pose (its model's
// bounding box projected), so nothing but the poses being refined and the masks is used.
#pragma once

#include <filesystem>
#include <functional>
#include <span>
#include <vector>

#include "engine/geometry.h"
#include "engine/mask_stats.h"
#include "envs/bop_dataset.h"

namespace posefree {

// The box (whole pixels, BOP's [x, x + width) convention) of the 8 corners of `object`'s model
// bounding box at `pose`, projected through K and clipped to the width x height image; empty
// (all zero) when the object is behind the camera or outside the image.
BoundingBox projected_model_box(const BopObjectInfo& object, const Pose& pose, const Intrinsics& K, int width,
                                int height);

// Intersection over union of two boxes; 0 when either is empty.
double box_iou(const BoundingBox& a, const BoundingBox& b);

// Matches instances to masks, the instances in priority order: each takes the unused mask whose
// box overlaps its own most; where no unused mask overlaps it, the used one that overlaps most
// (a second estimate of an instance: BOP allows several). Returns each instance's mask index, -1
// where no mask overlaps it at all.
std::vector<int> match_boxes(std::span<const BoundingBox> instances, std::span<const BoundingBox> masks);

// For each image of `dataset`, reads the masks folder_of_scene(scene_id)/IMAGE_K.png (IMAGE the
// 6-digit image id, K any number: BOP's mask layout) and attaches the matched file to each
// annotation, as its `mask_visib` (visible = true: what a segmentation gives) or `mask`.
// Annotations go in order of score (highest first), then as listed. Annotations no mask
// overlaps are left without one and counted in a warning that names the first. Returns the
// number of annotations that got a mask. Throws ImageError for a mask file that cannot be read.
size_t match_mask_files(BopDataset& dataset, const std::function<std::filesystem::path(int scene_id)>& folder_of_scene,
                        bool visible);

}  // namespace posefree
