#include "envs/instance_masks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine/image_io.h"

namespace posefree {
namespace fs = std::filesystem;

BoundingBox projected_model_box(const BopObjectInfo& object, const Pose& pose, const Intrinsics& K, int width,
                                int height) {
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (int corner = 0; corner < 8; ++corner) {
    const glm::dvec3 p = object.min + object.size * glm::dvec3(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
    const glm::dvec3 c = pose.R * p + pose.t;
    if (!(c.z > 0)) return {};  // a corner behind the camera: no meaningful box
    const glm::dvec2 uv = project(K, c);
    x0 = std::min(x0, uv.x), y0 = std::min(y0, uv.y), x1 = std::max(x1, uv.x), y1 = std::max(y1, uv.y);
  }
  // Pixel k covers [k - 0.5, k + 0.5) in OpenCV coordinates.
  const int left = std::max(0, int(std::floor(x0 + 0.5))), top = std::max(0, int(std::floor(y0 + 0.5)));
  const int right = std::min(width, int(std::ceil(x1 + 0.5))), bottom = std::min(height, int(std::ceil(y1 + 0.5)));
  if (right <= left || bottom <= top) return {};
  return {left, top, right - left, bottom - top};
}

double box_iou(const BoundingBox& a, const BoundingBox& b) {
  const double iw = std::min(a.x + a.width, b.x + b.width) - std::max(a.x, b.x);
  const double ih = std::min(a.y + a.height, b.y + b.height) - std::max(a.y, b.y);
  if (iw <= 0 || ih <= 0) return 0.0;
  const double inter = iw * ih;
  return inter / (double(a.width) * a.height + double(b.width) * b.height - inter);
}

std::vector<int> match_boxes(std::span<const BoundingBox> instances, std::span<const BoundingBox> masks) {
  std::vector<int> match(instances.size(), -1);
  std::vector<bool> taken(masks.size(), false);
  for (size_t i = 0; i < instances.size(); ++i) {
    double best_free = 0, best_taken = 0;
    int free = -1, used = -1;
    for (size_t m = 0; m < masks.size(); ++m) {
      const double iou = box_iou(instances[i], masks[m]);
      if (!taken[m] && iou > best_free) best_free = iou, free = int(m);
      if (taken[m] && iou > best_taken) best_taken = iou, used = int(m);
    }
    match[i] = free >= 0 ? free : used;
    if (free >= 0) taken[size_t(free)] = true;
  }
  return match;
}

namespace {

// The mask files of `folder` (IMAGE_K.png, both numbers), by image id, then by K.
std::map<int, std::map<int, fs::path>> mask_files_in(const fs::path& folder) {
  std::map<int, std::map<int, fs::path>> out;
  if (!fs::is_directory(folder)) return out;
  const auto number = [](const std::string& text) {
    const bool ok = !text.empty() && text.size() < 9 &&
                    std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
    return ok ? std::stoi(text) : -1;
  };
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (entry.path().extension() != ".png") continue;
    const std::string stem = entry.path().stem().string();
    const size_t underscore = stem.find('_');
    if (underscore == std::string::npos) continue;
    const int im_id = number(stem.substr(0, underscore)), k = number(stem.substr(underscore + 1));
    if (im_id >= 0 && k >= 0) out[im_id].emplace(k, entry.path());
  }
  return out;
}

}  // namespace

size_t match_mask_files(BopDataset& dataset, const std::function<fs::path(int scene_id)>& folder_of_scene,
                        bool visible) {
  size_t matched = 0, unmatched = 0;
  std::string first_unmatched;
  std::map<int, std::map<int, std::map<int, fs::path>>> listed;  // scene -> its folder's files, listed once
  for (BopImage& image : dataset.images_to_update()) {
    const fs::path folder = folder_of_scene(image.scene_id);
    auto scene = listed.find(image.scene_id);
    if (scene == listed.end()) scene = listed.emplace(image.scene_id, mask_files_in(folder)).first;
    static const std::map<int, fs::path> none;
    const auto of_image = scene->second.find(image.im_id);
    std::vector<fs::path> files;
    std::vector<BoundingBox> mask_boxes;
    for (const auto& [k, path] : of_image == scene->second.end() ? none : of_image->second) {
      files.push_back(path);
      const Image8 mask = read_image(path, 1);
      // An empty mask's box is empty and overlaps nothing.
      mask_boxes.push_back(compute_mask_stats(mask.pixels, {}, mask.width, mask.height).bbox.value_or(BoundingBox{}));
    }
    std::vector<size_t> order(image.annotations.size());
    std::iota(order.begin(), order.end(), size_t(0));
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return image.annotations[a].score > image.annotations[b].score;
    });
    std::vector<BoundingBox> boxes;
    for (const size_t i : order) {
      const BopAnnotation& a = image.annotations[i];
      boxes.push_back(projected_model_box(dataset.objects().at(a.obj_id), a.pose, image.K, image.width, image.height));
    }
    const std::vector<int> match = match_boxes(boxes, mask_boxes);
    for (size_t n = 0; n < order.size(); ++n) {
      BopAnnotation& a = image.annotations[order[n]];
      (visible ? a.mask_visib : a.mask) = match[n] >= 0 ? files[size_t(match[n])] : fs::path{};
      if (match[n] >= 0) {
        ++matched;
      } else if (unmatched++ == 0) {
        first_unmatched = fmt::format("scene {} image {} object {} ({} mask files in {})", a.scene_id, a.im_id,
                                      a.obj_id, files.size(), folder.string());
      }
    }
  }
  if (unmatched > 0)
    spdlog::warn("{} instances have no mask whose box overlaps their pose's box, the first: {}", unmatched,
                 first_unmatched);
  return matched;
}

}  // namespace posefree
