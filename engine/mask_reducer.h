// Per-hypothesis mask statistics computed on the device (shaders/reduce_masks.comp) from the
// visibility buffer: area, intersection and union with the hypothesis' target mask, centroid
// sums and box. Only these scalars (48 bytes per hypothesis) are read back.
#pragma once

#include <vector>

#include "engine/batch_renderer.h"
#include "engine/mask_stats.h"
#include "engine/target_masks.h"

namespace posefree {

class MaskReducer {
 public:
  // `targets` may be null: then every hypothesis must have target -1 (no target).
  MaskReducer(vulkan::Context& ctx, const BatchRenderer& renderer, const TargetMasks* targets);

  // Records the reduction of the renderer's last batch (after its record(), same submission).
  // Throws std::invalid_argument if a hypothesis names a target that does not exist.
  void record(const vk::raii::CommandBuffer& cmd);
  // Results of the last reduction, one per hypothesis; call after the submission completed.
  std::vector<MaskStats> results() const;

 private:
  const BatchRenderer& renderer_;
  const TargetMasks* targets_;
  int count_ = 0;
  vulkan::Buffer stats_;
  vulkan::Buffer no_targets_;  // bound when there is no target set
  vulkan::ComputeKernel kernel_;
};

}  // namespace posefree
