// The reward's statistics of a batch without a visibility buffer: after the compute rasteriser's
// vertex pass (shaders/transform_vertices.comp), one fused pass (shaders/silhouette_stats.comp)
// in which one workgroup per hypothesis rasterises its mesh's silhouette into a bit mask in
// shared memory and reduces it against the hypothesis' target (a TargetMasks slot, read as bits).
// The numbers equal BatchRenderer + MaskReducer's exactly (the same coverage rule); only
// MaskStats come back. It is the fast path for scoring (IoU, centroid, box), which needs no
// depth, triangle id or image.
//
// The pass sets triangles up in 32-bit integers only, and so leaves three kinds of hypothesis
// to the general path: one with a triangle 128 px or more across (its box, in either direction),
// one with a triangle crossing the near plane or the guard band (not clipped here), and one whose
// triangles would take a subgroup beyond llvmpipe's loop limit (many spanning many rows;
// shaders/raster_fill.glsl). Such a hypothesis comes back empty (nullopt), and the caller scores
// it with the general path (envs/mask_scorer.cpp does).
#pragma once

#include <optional>
#include <span>
#include <vector>

#include "engine/gpu_mesh_table.h"
#include "engine/mask_stats.h"
#include "engine/target_masks.h"

namespace posefree {

class SilhouetteStats {
 public:
  // Whether a width x height raster fits the pass's shared bit mask (up to 3072 words of 32
  // pixels: 256x256, 384x256, ...).
  static bool supports(int width, int height);
  // And whether this device has the pass's 12 KiB of shared memory (every Vulkan device does: the
  // minimum is 16 KiB).
  static bool supports(const vulkan::Context& ctx, int width, int height);

  // Scores against `targets` (its size is the raster's), at most max_batch hypotheses per record.
  // Throws std::invalid_argument when the size is not supported or max_batch is out of range,
  // vulkan::VulkanError when the device lacks the shared memory.
  SilhouetteStats(vulkan::Context& ctx, const TargetMasks& targets, int max_batch,
                  float near_mm = kDefaultNearMm);

  // Records the pass for `hypotheses` (validated as BatchRenderer::record does; target -1: none).
  // One record() per submission.
  void record(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes,
              std::span<const Hypothesis> hypotheses);
  // After the submission: per hypothesis its statistics, or nullopt where a triangle is 128 px
  // or more across or needs clipping, or the loop budget ran out (score those with
  // BatchRenderer + MaskReducer).
  std::vector<std::optional<MaskStats>> results() const;
  // Device memory this pass holds (its projected-vertex scratch grows with the meshes drawn).
  vk::DeviceSize memory_bytes() const { return hypotheses_.size() + stats_.size() + projected_.size(); }

 private:
  vulkan::Context& ctx_;
  const TargetMasks& targets_;
  int max_batch_;
  float near_mm_;
  int count_ = 0;
  uint64_t recorded_in_submission_ = ~uint64_t(0);
  uint64_t bound_mesh_id_ = 0;
  vulkan::Buffer hypotheses_, stats_;
  // Sizes the projected vertices for count_ hypotheses and points the descriptors at them and at
  // `meshes`.
  void bind(const GpuMeshTable& meshes, uint32_t max_vertices);
  int per_dispatch_ = 1;      // hypotheses per dispatch (the projected vertices' budget)
  vulkan::Buffer projected_;  // [per_dispatch_][vertices] ScreenVertexGpu
  vk::raii::BufferView projected_view_{nullptr};  // of projected_, as RGBA32I texels
  vulkan::ComputeKernel transform_, kernel_;
};

}  // namespace posefree
