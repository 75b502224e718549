// The conventional way to score a pose: copy the whole rendered image to the host and compute
// mask statistics there. Kept as the baseline the profiler compares the GPU reductions against
// (and as a second path tests can check them with). It copies the 8-byte visibility words, not
// a 1-byte mask: 128 KiB instead of 16 KiB at 128x128, a cost that is small beside the
// rendering (docs/engine.md) and that makes the baseline if anything slower than it could be.
#pragma once

#include <vector>

#include "engine/batch_renderer.h"
#include "engine/mask_stats.h"

namespace posefree {

class MaskReadback {
 public:
  MaskReadback(vulkan::Context& ctx, const BatchRenderer& renderer);

  // Records a copy of the last batch's visibility buffer into host memory.
  void record(const vk::raii::CommandBuffer& cmd);
  // Mask of hypothesis i of the last copied batch (width * height bytes, 255/0), computed on
  // the CPU from the copy.
  std::vector<uint8_t> mask(int i) const;

 private:
  const BatchRenderer& renderer_;
  int copied_ = 0;  // images in the last copy
  vulkan::Buffer host_;
};

}  // namespace posefree
