#include "envs/detection_targets.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "envs/instance_masks.h"

namespace posefree {

std::string to_string(NoTarget reason) {
  switch (reason) {
    case NoTarget::kNone: return "matched";
    case NoTarget::kNoDetection: return "no detection of its class";
    case NoTarget::kNoOverlap: return "no detection of its class overlaps it";
    case NoTarget::kBoxOnly: return "its detection is a box without a mask";
  }
  return "?";
}

namespace {

// `mask` grown by `radius` pixels (a square neighbourhood: a max over rows, then over columns).
std::vector<uint8_t> dilate(const std::vector<uint8_t>& mask, int width, int height, int radius) {
  if (radius <= 0) return mask;
  std::vector<uint8_t> rows(mask.size(), 0), out(mask.size(), 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      if (mask[size_t(y) * width + x])
        for (int k = std::max(0, x - radius); k <= std::min(width - 1, x + radius); ++k) rows[size_t(y) * width + k] = 255;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      if (rows[size_t(y) * width + x])
        for (int k = std::max(0, y - radius); k <= std::min(height - 1, y + radius); ++k) out[size_t(k) * width + x] = 255;
  return out;
}

}  // namespace

DetectionTargets::DetectionTargets(const BopDataset& dataset, std::vector<Detection> detections,
                                   const DetectionTargetConfig& config, std::string source)
    : detections_(std::move(detections)), config_(config), source_(std::move(source)) {
  // Each image's usable detections of each class.
  std::map<std::tuple<int, int, int>, std::vector<int>> by_class;
  for (size_t d = 0; d < detections_.size(); ++d) {
    const Detection& det = detections_[d];
    by_image_[{det.scene_id, det.im_id}].push_back(int(d));
    const BopImage* image = dataset.find_image(det.scene_id, det.im_id);
    if (image && det.mask && (det.mask->width != image->width || det.mask->height != image->height))
      throw DetectionsError(fmt::format("{}: detection {}: its segmentation is {}x{} but scene {} image {} is {}x{}",
                                        source_, det.index, det.mask->width, det.mask->height, det.scene_id,
                                        det.im_id, image->width, image->height));
    // A segmentation that is empty (the detector saw nothing of the object) is no target.
    uint64_t area = det.mask ? 0 : 1;
    if (det.mask)
      for (size_t k = 1; k < det.mask->counts.size(); k += 2) area += det.mask->counts[k];
    if (det.score >= config_.min_score && area > 0) by_class[{det.scene_id, det.im_id, det.obj_id}].push_back(int(d));
  }
  for (const BopImage& image : dataset.images()) {
    std::map<int, std::vector<const BopAnnotation*>> by_object;  // each in order of score
    for (const BopAnnotation& a : image.annotations) by_object[a.obj_id].push_back(&a);
    for (auto& [obj_id, annotations] : by_object) {
      std::stable_sort(annotations.begin(), annotations.end(),
                       [](const BopAnnotation* a, const BopAnnotation* b) { return a->score > b->score; });
      const auto found = by_class.find({image.scene_id, image.im_id, obj_id});
      const std::vector<int> none;
      const std::vector<int>& candidates = found == by_class.end() ? none : found->second;
      std::vector<BoundingBox> estimate_boxes, detection_boxes;
      for (const BopAnnotation* a : annotations)
        estimate_boxes.push_back(
            projected_model_box(dataset.objects().at(obj_id), a->pose, image.K, image.width, image.height));
      for (const int d : candidates) {  // a detector need not clip its boxes; the projected ones are
        const BoundingBox& b = detections_[size_t(d)].box;
        const int x0 = std::clamp(b.x, 0, image.width), y0 = std::clamp(b.y, 0, image.height);
        const int x1 = std::clamp(b.x + b.width, 0, image.width), y1 = std::clamp(b.y + b.height, 0, image.height);
        detection_boxes.push_back({x0, y0, x1 - x0, y1 - y0});
      }
      const std::vector<int> match = match_boxes(estimate_boxes, detection_boxes);
      for (size_t i = 0; i < annotations.size(); ++i) {
        Match m{.annotation = annotations[i]};
        if (match[i] >= 0) {
          m.detection = candidates[size_t(match[i])];
          m.reason = detections_[size_t(m.detection)].mask ? NoTarget::kNone : NoTarget::kBoxOnly;
        } else {
          m.reason = candidates.empty() ? NoTarget::kNoDetection : NoTarget::kNoOverlap;
        }
        matches_.push_back(m);
      }
    }
  }
  std::sort(matches_.begin(), matches_.end(), [](const Match& a, const Match& b) {
    return std::less<const BopAnnotation*>()(a.annotation, b.annotation);
  });
}

const DetectionTargets::Match& DetectionTargets::match_of(const BopAnnotation& annotation) const {
  const auto it = std::lower_bound(matches_.begin(), matches_.end(), &annotation, [](const Match& m, const BopAnnotation* a) {
    return std::less<const BopAnnotation*>()(m.annotation, a);
  });
  if (it == matches_.end() || it->annotation != &annotation)
    throw std::invalid_argument(fmt::format("detection targets: scene {} image {} object {} is not an instance of "
                                            "the dataset they were matched in", annotation.scene_id,
                                            annotation.im_id, annotation.obj_id));
  return *it;
}

const Detection* DetectionTargets::detection_of(const BopAnnotation& annotation) const {
  const Match& m = match_of(annotation);
  return m.detection >= 0 ? &detections_[size_t(m.detection)] : nullptr;
}

NoTarget DetectionTargets::reason(const BopAnnotation& annotation) const { return match_of(annotation).reason; }

DetectionTargets::Masks DetectionTargets::masks_of(const BopAnnotation& annotation, std::span<const uint8_t> occluders,
                                                   int width, int height) const {
  const Match& m = match_of(annotation);
  if (m.reason != NoTarget::kNone)
    throw std::invalid_argument(fmt::format("detection targets: scene {} image {} object {} has no detection ({})",
                                            annotation.scene_id, annotation.im_id, annotation.obj_id,
                                            to_string(m.reason)));
  const Detection& own = detections_[size_t(m.detection)];
  if (occluders.size() != size_t(width) * height)
    throw std::invalid_argument(fmt::format("detection targets: {} bytes of occluders for a {}x{} image",
                                            occluders.size(), width, height));
  Masks out{.target = detection_mask(own, width, height)};
  // The edge band outside the mask's outline joins the ignore region.
  const std::optional<BoundingBox> box = compute_mask_stats(out.target, {}, width, height).bbox;
  const int band = !box || config_.edge_band <= 0
                       ? 0
                       : std::max(1, int(std::lround(config_.edge_band * std::max(box->width, box->height))));
  out.ignore = dilate(out.target, width, height, band);
  // The other detections' masks are the image's occluders less the target (its own detection's
  // mask is the target), so the union of all of them serves every estimate of the image.
  for (size_t p = 0; p < out.ignore.size(); ++p) out.ignore[p] = (out.ignore[p] || occluders[p]) && !out.target[p] ? 255 : 0;
  return out;
}

DetectionTargets::Masks DetectionTargets::masks_of(const BopAnnotation& annotation, int width, int height) const {
  return masks_of(annotation, occluders_of(annotation.scene_id, annotation.im_id, width, height), width, height);
}

std::vector<uint8_t> DetectionTargets::occluders_of(int scene_id, int im_id, int width, int height) const {
  std::vector<uint8_t> out(size_t(width) * height, 0);
  const auto image = by_image_.find({scene_id, im_id});
  if (image == by_image_.end()) return out;
  for (const int d : image->second) {
    const Detection& det = detections_[size_t(d)];
    if (det.score < config_.occluder_min_score) continue;
    const std::vector<uint8_t> mask = detection_mask(det, width, height);
    for (size_t p = 0; p < mask.size(); ++p) out[p] |= mask[p];
  }
  return out;
}

}  // namespace posefree
