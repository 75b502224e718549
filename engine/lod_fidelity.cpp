#include "engine/lod_fidelity.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <spdlog/spdlog.h>

#include "engine/batch_renderer.h"
#include "engine/mask_reducer.h"
#include "engine/mesh_lod.h"
#include "engine/target_masks.h"
#include "engine/views.h"

namespace posefree {

namespace {

// The full mesh's masks at a set of poses, as targets, and each LOD's masks reduced against
// them. The poses go in chunks of what one submission holds. The full mesh's masks are rendered
// once and kept on the device when all of them fit one target set (64 views at 640 px are 26 MB),
// so that trying several LODs costs one full-mesh render, not one per LOD (a 5M-triangle mesh
// renders about 2 views a second on 2 cores); otherwise each chunk's are rendered again per LOD.
// A full mesh beyond the compute passes' loop budget on a CPU device (GpuMeshTable::
// check_loop_budget) is drawn by the fixed-function rasteriser, which has none: the LOD of such a
// mesh is what a user is told to draw it with.
class FidelityMeter {
 public:
  FidelityMeter(vulkan::Context& ctx, const Mesh& full, std::span<const Hypothesis> hypotheses,
                int width, int height)
      : ctx_(ctx),
        hypotheses_(hypotheses.begin(), hypotheses.end()),
        n_(int(hypotheses.size())),
        chunk_(std::max(1, std::min(n_, BatchRenderer::max_batch_for(ctx, width, height)))),
        keep_all_(fits_one_target_set(ctx, width, height, n_)),
        gpu_full_(ctx, full),
        renderer_(ctx, {.width = width, .height = height, .max_batch = chunk_}),
        targets_(ctx, width, height, keep_all_ ? std::max(n_, 1) : chunk_),
        reducer_(ctx, renderer_, &targets_) {
    if (!gpu_full_.within_loop_budget(ctx, 0))
      full_by_pipeline_.emplace(ctx, RendererOptions{.width = width, .height = height, .max_batch = chunk_,
                                                     .rasterizer = Rasterizer::kPipeline});
    if (!keep_all_) return;
    for (int first = 0; first < n_; first += chunk_) store_full(first, first);
  }

  LodFidelity measure(const Mesh& lod) {
    const GpuMeshTable gpu_lod(ctx_, lod);
    LodFidelity f{0.0, 1.0, n_};
    int counted = 0;
    for (int first = 0; first < n_; first += chunk_) {
      const int slot = keep_all_ ? first : 0;
      if (!keep_all_) store_full(first, slot);
      std::vector<Hypothesis> batch = chunk_at(first);
      for (size_t i = 0; i < batch.size(); ++i) batch[i].target = slot + int(i);
      ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        renderer_.record(cmd, gpu_lod, batch);
        reducer_.record(cmd);
      });
      for (const MaskStats& s : reducer_.results()) {
        if (s.union_area == 0) continue;  // neither mesh visible: says nothing about the LOD
        f.mean_iou += s.iou();
        f.min_iou = std::min(f.min_iou, s.iou());
        ++counted;
      }
    }
    f.mean_iou = counted ? f.mean_iou / counted : 1.0;
    return f;
  }

 private:
  // The byte masks of `count` targets (the larger of a target set's two buffers) within the
  // device's storage-buffer range.
  static bool fits_one_target_set(vulkan::Context& ctx, int width, int height, int count) {
    const double bytes = double(width) * height * count;
    return bytes <= double(ctx.limits().maxStorageBufferRange);
  }

  std::vector<Hypothesis> chunk_at(int first) const {
    return {hypotheses_.begin() + first, hypotheses_.begin() + std::min(n_, first + chunk_)};
  }

  // Renders the full mesh at the chunk starting at pose `first` into slots from `slot`.
  void store_full(int first, int slot) {
    std::vector<Hypothesis> batch = chunk_at(first);
    for (auto& h : batch) h.target = -1;
    BatchRenderer& renderer = full_by_pipeline_ ? *full_by_pipeline_ : renderer_;
    ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, gpu_full_, batch);
      targets_.record_store(cmd, renderer, slot);
    });
  }

  vulkan::Context& ctx_;
  std::vector<Hypothesis> hypotheses_;
  int n_, chunk_;
  bool keep_all_;
  GpuMeshTable gpu_full_;
  BatchRenderer renderer_;                          // the LODs, and the full mesh
  std::optional<BatchRenderer> full_by_pipeline_;  // the full mesh, beyond the loop budget
  TargetMasks targets_;
  MaskReducer reducer_;
};

}  // namespace

LodFidelity measure_lod_fidelity(vulkan::Context& ctx, const Mesh& full, const Mesh& lod,
                                 std::span<const Hypothesis> hypotheses, int width, int height) {
  return FidelityMeter(ctx, full, hypotheses, width, height).measure(lod);
}

LodChoice choose_lod(vulkan::Context& ctx, const Mesh& full, int resolution, double min_fidelity) {
  const auto views = standard_views(full, resolution);
  if (lod_triangle_budget(resolution) >= full.triangle_count())
    return {full, {1.0, 1.0, int(views.size())}};
  FidelityMeter meter(ctx, full, views, resolution, resolution);
  for (size_t budget = lod_triangle_budget(resolution);; budget *= 2) {
    if (budget >= full.triangle_count()) return {full, {1.0, 1.0, int(views.size())}};
    Mesh lod = simplify_mesh(full, budget);
    const LodFidelity f = meter.measure(lod);
    spdlog::debug("LOD of '{}' at {} px: {} triangles, fidelity {:.4f} (min {:.4f})", full.name,
                  resolution, lod.triangle_count(), f.mean_iou, f.min_iou);
    if (f.mean_iou >= min_fidelity) return {std::move(lod), f};
  }
}


LodChoice make_lod(vulkan::Context& ctx, const Mesh& full, const std::string& spec, int resolution) {
  if (spec == "none") return {full, {1.0, 1.0, 0}};
  if (spec == "auto") return choose_lod(ctx, full, resolution);
  size_t triangles = 0;
  try {
    size_t used = 0;
    triangles = std::stoul(spec, &used);
    if (used != spec.size() || triangles == 0) throw std::invalid_argument(spec);
  } catch (const std::exception&) {
    throw std::invalid_argument("LOD '" + spec + "' is not none, auto or a positive triangle count");
  }
  Mesh lod = simplify_mesh(full, triangles);
  const auto views = standard_views(full, resolution);
  const LodFidelity f = measure_lod_fidelity(ctx, full, lod, views, resolution, resolution);
  return {std::move(lod), f};
}

}  // namespace posefree
