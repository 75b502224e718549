#include "engine/pose_renderer.h"

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

namespace posefree {
namespace {

// Hypotheses per submission: as many as asked and as the device's buffers hold at this size.
int batch_size(const vulkan::Context& ctx, const PoseRendererOptions& o) {
  if (o.width <= 0 || o.height <= 0)
    throw std::invalid_argument(fmt::format("render size {}x{} must be positive", o.width, o.height));
  if (o.max_batch <= 0) throw std::invalid_argument(fmt::format("max_batch {} must be positive", o.max_batch));
  const int batch = std::min(o.max_batch, BatchRenderer::max_batch_for(ctx, o.width, o.height));
  if (batch < 1)
    throw std::invalid_argument(
        fmt::format("{}x{} is too large for one hypothesis on this device", o.width, o.height));
  return batch;
}

int selection_key(const ExportSelection& what) { return int(what.mask) | int(what.depth) << 1 | int(what.color) << 2; }

bool any_pixel(std::span<const uint8_t> mask) {
  return std::any_of(mask.begin(), mask.end(), [](uint8_t v) { return v != 0; });
}

}  // namespace

PoseRenderer::PoseRenderer(vulkan::Context& ctx, Mesh mesh, const PoseRendererOptions& options)
    : ctx_(ctx),
      options_(options),
      full_(std::move(mesh)),
      lod_(make_lod(ctx, full_, options.lod, std::max(options.width, options.height))),
      gpu_full_(ctx, full_),
      gpu_lod_(ctx, lod_.mesh),
      batch_(batch_size(ctx, options)),
      renderer_(ctx, {.width = options.width, .height = options.height, .max_batch = batch_,
                      .rasterizer = options.rasterizer}),
      targets_(ctx, options.width, options.height, 1),
      reducer_(ctx, renderer_, &targets_) {}

PoseRenderer::~PoseRenderer() = default;

void PoseRenderer::set_target_mask(std::span<const uint8_t> mask) {
  if (mask.size() != size_t(width()) * height())
    throw std::invalid_argument(fmt::format("the target mask has {} pixels; the renderer draws {}x{} = {}",
                                            mask.size(), width(), height(), size_t(width()) * height()));
  if (!any_pixel(mask))
    throw std::invalid_argument("the target mask is empty (no nonzero pixel): every IoU would be 0");
  targets_.upload(0, mask);
  has_target_ = true;
}

std::vector<uint8_t> PoseRenderer::set_target_pose(const Pose& pose, const Intrinsics& K) {
  if (!is_valid_pose(pose))
    throw std::invalid_argument("the target pose is not a finite rigid transform (R a rotation)");
  ImageExporter* masks = exporter_for({.mask = true});
  const Hypothesis target{pose, K, -1};
  ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer_.record(cmd, gpu_full_, std::span(&target, 1));
    targets_.record_store(cmd, renderer_, 0);
    masks->record(cmd);
  });
  const auto mask = masks->images().mask_of(0);
  if (!any_pixel(mask))
    throw std::invalid_argument(fmt::format(
        "the target pose draws nothing in the {}x{} image (is it in front of the camera, t in mm?)", width(),
        height()));
  has_target_ = true;
  return {mask.begin(), mask.end()};
}

void PoseRenderer::clear_target() { has_target_ = false; }

ImageExporter* PoseRenderer::exporter_for(const ExportSelection& what) {
  const int key = selection_key(what);
  if (key == 0) return nullptr;
  for (auto& [k, exporter] : exporters_)
    if (k == key) return exporter.get();
  exporters_.emplace_back(key, std::make_unique<ImageExporter>(ctx_, renderer_, what));
  return exporters_.back().second.get();
}

void PoseRenderer::render(std::span<const Pose> poses, const Intrinsics& K, const ExportSelection& what,
                          const BatchCallback& each) {
  for (size_t i = 0; i < poses.size(); ++i)
    if (!is_valid_pose(poses[i]))
      throw std::invalid_argument(fmt::format("pose {} is not a finite rigid transform (R a rotation)", i));
  ImageExporter* exporter = exporter_for(what);
  std::vector<Hypothesis> chunk;
  for (size_t first = 0; first < poses.size(); first += size_t(batch_)) {
    chunk.clear();
    for (size_t i = first; i < std::min(poses.size(), first + size_t(batch_)); ++i)
      chunk.push_back({poses[i], K, has_target_ ? 0 : -1});
    ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer_.record(cmd, gpu_lod_, chunk);
      if (has_target_) reducer_.record(cmd);
      if (exporter) exporter->record(cmd);
    });
    const ImageBatchView images =
        exporter ? exporter->images() : ImageBatchView{.count = int(chunk.size()), .width = width(), .height = height()};
    const std::vector<MaskStats> stats = has_target_ ? reducer_.results() : std::vector<MaskStats>{};
    each(int(first), images, stats);
  }
}

}  // namespace posefree
