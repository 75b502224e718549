#include "envs/mask_scorer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "envs/zoom.h"

namespace posefree {
namespace {

constexpr double kMinFrameHeightPx = 8.0;
// The first frame of a rendered target is placed around the projected corners of the mesh's
// bounding box, which contain the silhouette; a little margin keeps it off the border.
constexpr double kCoarseScale = 1.1;

RendererOptions renderer_options(const vulkan::Context& ctx, const ScorerConfig& config) {
  if (config.width <= 0 || config.height <= 0 || !(config.scale >= 1.0) || config.max_batch < 0)
    throw std::invalid_argument(fmt::format(
        "mask scorer: frame {}x{}, scale {} and max batch {} must be positive (scale >= 1)",
        config.width, config.height, config.scale, config.max_batch));
  const int fits = BatchRenderer::max_batch_for(ctx, config.width, config.height);
  return {.width = config.width, .height = config.height,
          .max_batch = config.max_batch > 0 ? config.max_batch : std::min(1024, fits)};
}

// Box of the projections of the 8 corners of `bounds` at `pose` (all in front of the camera).
BoundingBox projected_bounds_box(const Bounds& bounds, const Pose& pose, const Intrinsics& K) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 p{c & 1 ? bounds.max.x : bounds.min.x, c & 2 ? bounds.max.y : bounds.min.y,
                       c & 4 ? bounds.max.z : bounds.min.z};
    const glm::dvec3 cam = pose.R * p + pose.t;
    if (!(cam.z > kDefaultNearMm))
      throw std::invalid_argument(fmt::format(
          "mask scorer: the target pose puts part of the object behind the near plane (corner at "
          "z = {:.1f} mm)", cam.z));
    const glm::dvec2 uv = project(K, cam);
    x0 = std::min(x0, uv.x), y0 = std::min(y0, uv.y), x1 = std::max(x1, uv.x), y1 = std::max(y1, uv.y);
  }
  // Pixel centres at integer u: the pixels whose centres the corners span, plus one each side.
  const int ix = int(std::floor(x0)), iy = int(std::floor(y0));
  return {ix, iy, int(std::ceil(x1)) - ix + 1, int(std::ceil(y1)) - iy + 1};
}

}  // namespace

Window frame_around(const BoundingBox& box, double scale) {
  const double half = std::max({0.5 * box.height, 0.5 * box.width / kZoomAspect, 0.5 * kMinFrameHeightPx / scale});
  const double h = 2.0 * scale * half, w = h * kZoomAspect;
  const double cx = box.x + 0.5 * box.width, cy = box.y + 0.5 * box.height;
  return {cx - 0.5 * w, cy - 0.5 * h, w, h};
}

MaskScorer::MaskScorer(vulkan::Context& ctx, const GpuMeshTable& meshes, std::vector<Bounds> bounds,
                       const ScorerConfig& config, int capacity)
    : ctx_(ctx), meshes_(meshes), bounds_(std::move(bounds)), config_(config), capacity_(capacity),
      renderer_(ctx, renderer_options(ctx, config)),
      targets_(ctx, config.width, config.height, std::max(capacity, 1)),
      reducer_(ctx, renderer_, &targets_), timer_(ctx, {"render", "reductions"}),
      frames_(size_t(std::max(capacity, 0))) {
  if (capacity <= 0)
    throw std::invalid_argument("mask scorer: capacity must be positive, not " + std::to_string(capacity));
  if (config.fused && SilhouetteStats::supports(ctx, config.width, config.height))
    silhouettes_ = std::make_unique<SilhouetteStats>(ctx, targets_, renderer_.options().max_batch,
                                                     renderer_.options().near_mm);
  if (bounds_.size() != meshes.size())
    throw std::invalid_argument(fmt::format("mask scorer: {} bounds for {} meshes", bounds_.size(), meshes.size()));
}

void MaskScorer::check_slot(int slot) const {
  if (slot < 0 || slot >= capacity_)
    throw std::invalid_argument(fmt::format("mask scorer: slot {} outside 0..{}", slot, capacity_ - 1));
}

const TargetFrame& MaskScorer::target(int slot) const {
  check_slot(slot);
  if (!frames_[slot]) throw std::invalid_argument(fmt::format("mask scorer: slot {} has no target", slot));
  return *frames_[slot];
}

std::vector<MaskStats> MaskScorer::run(std::span<const Hypothesis> hyps, int store_first_slot) {
  ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    timer_.begin(cmd);
    renderer_.record(cmd, meshes_, hyps);
    timer_.mark(cmd, kRender);
    if (store_first_slot >= 0) targets_.record_store(cmd, renderer_, store_first_slot);
    reducer_.record(cmd);
    timer_.mark(cmd, kReduce);
  });
  timer_.collect();
  return reducer_.results();
}

std::vector<MaskStats> MaskScorer::run_fused(std::span<const Hypothesis> hyps) {
  if (!silhouettes_) return run(hyps);
  ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    timer_.begin(cmd);
    silhouettes_->record(cmd, meshes_, hyps);
    timer_.mark(cmd, kRender);
    timer_.mark(cmd, kReduce);
  });
  timer_.collect();
  const auto fused = silhouettes_->results();
  std::vector<MaskStats> out(hyps.size());
  std::vector<Hypothesis> clipped;  // to clip, or beyond the fused pass's loop budget
  std::vector<size_t> where;
  for (size_t i = 0; i < hyps.size(); ++i) {
    if (fused[i]) {
      out[i] = *fused[i];
    } else {
      clipped.push_back(hyps[i]);
      where.push_back(i);
    }
  }
  if (!clipped.empty()) {
    const auto general = run(clipped);
    for (size_t k = 0; k < where.size(); ++k) out[where[k]] = general[k];
  }
  return out;
}

FrameScore MaskScorer::to_full_image(const MaskStats& s, const TargetFrame& f) const {
  const double sx = f.window.width / config_.width, sy = f.window.height / config_.height;
  FrameScore out{.stats = s};
  if (s.centroid)  // OpenCV pixel coordinates: centre of frame pixel i is at edge i + 0.5
    out.stats.centroid = glm::dvec2(f.window.x + (s.centroid->x + 0.5) * sx - 0.5,
                                    f.window.y + (s.centroid->y + 0.5) * sy - 0.5);
  if (s.bbox) {
    const BoundingBox& b = *s.bbox;
    out.clipped = b.x == 0 || b.y == 0 || b.x + b.width == config_.width ||
                  b.y + b.height == config_.height;
    const int x0 = int(std::floor(f.window.x + b.x * sx)), y0 = int(std::floor(f.window.y + b.y * sy));
    const int x1 = int(std::ceil(f.window.x + (b.x + b.width) * sx));
    const int y1 = int(std::ceil(f.window.y + (b.y + b.height) * sy));
    out.stats.bbox = BoundingBox{x0, y0, x1 - x0, y1 - y0};
  }
  return out;
}

void MaskScorer::set_targets(std::span<const TargetRequest> requests) {
  std::vector<TargetRequest> rendered;
  for (const TargetRequest& r : requests) {
    check_slot(r.slot);
    if (r.mesh < 0 || r.mesh >= int(meshes_.size()))
      throw std::invalid_argument(fmt::format("mask scorer: slot {} names mesh {} of a table of {}", r.slot,
                                              r.mesh, meshes_.size()));
    if (r.pose) {
      if (!is_valid_pose(*r.pose))
        throw std::invalid_argument(fmt::format("mask scorer: the target pose of slot {} is not a "
                                                "finite rigid transform", r.slot));
      rendered.push_back(r);
    } else {
      set_given_target(r);
    }
  }
  if (!rendered.empty()) set_rendered_targets(rendered);
}

// Two passes: the silhouette's tight box is found in a frame around the projected bounding box,
// then the target is rendered into its final frame around that box and stored in its slot.
void MaskScorer::set_rendered_targets(std::span<const TargetRequest> requests) {
  std::vector<TargetRequest> sorted(requests.begin(), requests.end());
  std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.slot < b.slot; });
  const int max_batch = renderer_.options().max_batch;

  std::vector<TargetFrame> frames(sorted.size());
  for (size_t first = 0; first < sorted.size(); first += max_batch) {
    const size_t n = std::min(sorted.size() - first, size_t(max_batch));
    std::vector<Hypothesis> hyps(n);
    std::vector<TargetFrame> coarse(n);
    for (size_t i = 0; i < n; ++i) {
      const TargetRequest& r = sorted[first + i];
      coarse[i].window = frame_around(projected_bounds_box(bounds_[r.mesh], *r.pose, r.K), kCoarseScale);
      coarse[i].K_full = r.K;
      hyps[i] = {.pose = *r.pose, .K = crop_intrinsics(r.K, coarse[i].window, config_.width, config_.height),
                 .mesh = r.mesh};
    }
    const auto stats = run(hyps);
    for (size_t i = 0; i < n; ++i) {
      const TargetRequest& r = sorted[first + i];
      const FrameScore s = to_full_image(stats[i], coarse[i]);
      if (!s.stats.bbox)
        throw std::invalid_argument(fmt::format(
            "mask scorer: the target of slot {} renders empty (object out of view?)", r.slot));
      TargetFrame& f = frames[first + i];
      f.mesh = r.mesh;
      f.window = frame_around(*s.stats.bbox, config_.scale);
      f.K_full = r.K;
      f.K_frame = crop_intrinsics(r.K, f.window, config_.width, config_.height);
    }
  }
  // Final frames, one submission per run of consecutive slots (the store writes slot first + i).
  for (size_t first = 0; first < sorted.size();) {
    size_t n = 1;
    while (first + n < sorted.size() && int(n) < max_batch && sorted[first + n].slot == sorted[first].slot + int(n)) ++n;
    std::vector<Hypothesis> hyps(n);
    for (size_t i = 0; i < n; ++i)
      hyps[i] = {.pose = *sorted[first + i].pose, .K = frames[first + i].K_frame, .mesh = frames[first + i].mesh};
    const auto stats = run(hyps, sorted[first].slot);
    for (size_t i = 0; i < n; ++i) {
      TargetFrame& f = frames[first + i];
      const FrameScore s = to_full_image(stats[i], f);
      if (!s.stats.centroid)
        throw std::invalid_argument(fmt::format("mask scorer: the target of slot {} renders empty",
                                                sorted[first + i].slot));
      f.area = s.stats.area;
      f.centroid = *s.stats.centroid;
      f.box = *s.stats.bbox;
      frames_[sorted[first + i].slot] = f;
    }
    first += n;
  }
}

void MaskScorer::set_given_target(const TargetRequest& r) {
  const MaskView& m = r.mask;
  const std::string name = r.name.empty() ? fmt::format("slot {}", r.slot) : r.name;
  if (m.width <= 0 || m.height <= 0 || m.pixels.size() != size_t(m.width) * m.height)
    throw std::invalid_argument(fmt::format("mask scorer: the target mask of {} has {} bytes "
                                            "for {}x{} pixels", name, m.pixels.size(), m.width, m.height));
  int x0 = m.width, y0 = m.height, x1 = -1, y1 = -1;
  for (int y = 0; y < m.height; ++y)
    for (int x = 0; x < m.width; ++x)
      if (m.pixels[size_t(y) * m.width + x]) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  if (x1 < 0)
    throw std::invalid_argument(fmt::format(
        "mask scorer: the target mask of {} is empty (the instance is hidden entirely); an episode needs a "
        "target with at least one pixel: leave such instances out (refine and train: a minimum visible "
        "fraction such as --min-visib 0.05) or remove the mask and its estimate",
        name));
  const MaskView& ig = r.ignore;
  if (!ig.pixels.empty() && (ig.width != m.width || ig.height != m.height || ig.pixels.size() != m.pixels.size()))
    throw std::invalid_argument(fmt::format("mask scorer: the ignore region of {} is {}x{} ({} bytes) but its "
                                            "target mask is {}x{}", name, ig.width, ig.height, ig.pixels.size(),
                                            m.width, m.height));
  TargetFrame f;
  f.mesh = r.mesh;
  f.window = frame_around({x0, y0, x1 - x0 + 1, y1 - y0 + 1}, config_.scale);
  f.K_full = r.K;
  f.K_frame = crop_intrinsics(r.K, f.window, config_.width, config_.height);
  // Nearest sample at each frame pixel's centre, as the renderer samples coverage.
  const double sx = f.window.width / config_.width, sy = f.window.height / config_.height;
  const auto resample = [&](const MaskView& full) {
    std::vector<uint8_t> frame(size_t(config_.width) * config_.height, 0);
    for (int j = 0; j < config_.height; ++j) {
      const int y = int(std::floor(f.window.y + (j + 0.5) * sy));
      if (y < 0 || y >= full.height) continue;
      for (int i = 0; i < config_.width; ++i) {
        const int x = int(std::floor(f.window.x + (i + 0.5) * sx));
        if (x >= 0 && x < full.width && full.pixels[size_t(y) * full.width + x])
          frame[size_t(j) * config_.width + i] = 255;
      }
    }
    return frame;
  };
  const std::vector<uint8_t> frame = resample(m);
  const FrameScore s = to_full_image(compute_mask_stats(frame, {}, config_.width, config_.height), f);
  if (!s.stats.centroid)
    throw std::invalid_argument(fmt::format("mask scorer: the target mask of slot {} is too small "
                                            "to cover any pixel of a {}x{} frame", r.slot, config_.width, config_.height));
  targets_.upload(r.slot, frame, ig.pixels.empty() ? std::vector<uint8_t>{} : resample(ig));
  f.area = s.stats.area;
  f.centroid = *s.stats.centroid;
  f.box = {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
  frames_[r.slot] = f;
}

std::vector<FrameScore> MaskScorer::score(std::span<const ScoreRequest> requests) {
  const int max_batch = renderer_.options().max_batch;
  std::vector<FrameScore> out;
  out.reserve(requests.size());
  std::vector<Hypothesis> hyps;
  for (size_t first = 0; first < requests.size(); first += max_batch) {
    const size_t n = std::min(requests.size() - first, size_t(max_batch));
    hyps.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const ScoreRequest& r = requests[first + i];
      const TargetFrame& f = target(r.slot);
      if (!is_valid_pose(r.pose))
        throw std::invalid_argument(fmt::format("mask scorer: hypothesis {} (slot {}) is not a finite "
                                                "rigid transform", first + i, r.slot));
      hyps[i] = {.pose = r.pose, .K = f.K_frame, .target = r.slot, .mesh = f.mesh};
    }
    const auto stats = run_fused(hyps);
    for (size_t i = 0; i < n; ++i) out.push_back(to_full_image(stats[i], target(requests[first + i].slot)));
  }
  return out;
}

vk::DeviceSize MaskScorer::memory_bytes() const {
  return renderer_.memory_bytes() + targets_.buffer().size() + targets_.bits().size() +
         (silhouettes_ ? silhouettes_->memory_bytes() : 0);
}

}  // namespace posefree
