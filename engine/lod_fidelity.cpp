#include "engine/lod_fidelity.h"

#include <algorithm>
#include <cmath>

#include <spdlog/spdlog.h>

#include "engine/batch_renderer.h"
#include "engine/mask_reducer.h"
#include "engine/mesh_lod.h"
#include "engine/target_masks.h"
#include "engine/views.h"

namespace posefree {

LodFidelity measure_lod_fidelity(vulkan::Context& ctx, const Mesh& full, const Mesh& lod,
                                 std::span<const Hypothesis> hypotheses, int width, int height) {
  const int n = int(hypotheses.size());
  const int chunk = std::max(1, std::min(n, BatchRenderer::max_batch_for(ctx, width, height)));
  GpuMeshTable gpu_full(ctx, full), gpu_lod(ctx, lod);
  BatchRenderer renderer(ctx, {.width = width, .height = height, .max_batch = chunk});
  TargetMasks targets(ctx, width, height, chunk);
  MaskReducer reducer(ctx, renderer, &targets);
  LodFidelity f{0.0, 1.0, n};
  int counted = 0;
  for (int first = 0; first < n; first += chunk) {
    std::vector<Hypothesis> batch(hypotheses.begin() + first,
                                  hypotheses.begin() + std::min(n, first + chunk));
    for (auto& h : batch) h.target = -1;
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, gpu_full, batch);
      targets.record_store(cmd, renderer, 0);
    });
    for (size_t i = 0; i < batch.size(); ++i) batch[i].target = int(i);
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, gpu_lod, batch);
      reducer.record(cmd);
    });
    for (const MaskStats& s : reducer.results()) {
      if (s.union_area == 0) continue;  // neither mesh visible: says nothing about the LOD
      f.mean_iou += s.iou();
      f.min_iou = std::min(f.min_iou, s.iou());
      ++counted;
    }
  }
  f.mean_iou = counted ? f.mean_iou / counted : 1.0;
  return f;
}

LodChoice choose_lod(vulkan::Context& ctx, const Mesh& full, int resolution, double min_fidelity) {
  const auto views = standard_views(full, resolution);
  for (size_t budget = lod_triangle_budget(resolution);; budget *= 2) {
    if (budget >= full.triangle_count()) return {full, {1.0, 1.0, int(views.size())}};
    Mesh lod = simplify_mesh(full, budget);
    const LodFidelity f = measure_lod_fidelity(ctx, full, lod, views, resolution, resolution);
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
