#include "engine/mask_reducer.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "engine/gpu_records.h"
#include "engine/shader_library.h"
#include "shaders/gpu_layouts.h"

namespace posefree {
namespace {

using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
using DT = vk::DescriptorType;

}  // namespace

MaskReducer::MaskReducer(vulkan::Context& ctx, const BatchRenderer& renderer,
                         const TargetMasks* targets)
    : renderer_(renderer), targets_(targets) {
  const auto& opt = renderer.options();
  // The reductions sum pixel coordinates in 32 bits: W * H * max(W, H) must fit. Renders
  // without reductions (depth and colour exports, VSD) have no such limit.
  if (double(opt.width) * opt.height * std::max(opt.width, opt.height) >= 4294967296.0)
    throw std::invalid_argument("mask reducer: " + std::to_string(opt.width) + "x" +
                                std::to_string(opt.height) +
                                " is too large for the 32-bit mask reductions (max about 1600x1600)");
  if (targets && (targets->width() != opt.width || targets->height() != opt.height))
    throw std::invalid_argument("mask reducer: targets are " + std::to_string(targets->width()) +
                                "x" + std::to_string(targets->height()) + " but the renderer is " +
                                std::to_string(opt.width) + "x" + std::to_string(opt.height));
  stats_ = vulkan::Buffer(ctx, sizeof(gpu::MaskStatsGpu) * opt.max_batch,
                          vk::BufferUsageFlagBits::eStorageBuffer, vulkan::Buffer::Memory::kHostRead,
                          "mask statistics");
  if (!targets)
    no_targets_ = vulkan::Buffer(ctx, 16, vk::BufferUsageFlagBits::eStorageBuffer,
                                 vulkan::Buffer::Memory::kDevice, "empty target set");
  kernel_ = vulkan::ComputeKernel(ctx, shaders::reduce_masks_comp(),
                                  {DT::eStorageBuffer, DT::eStorageBuffer, DT::eStorageBuffer,
                                   DT::eStorageBuffer, DT::eStorageBuffer},
                                  sizeof(gpu::ReducePush));
  auto& d = kernel_.descriptors();
  d.write_buffer(0, renderer.visibility());
  d.write_buffer(1, renderer.hypotheses());
  d.write_buffer(2, targets ? targets->buffer() : no_targets_);
  d.write_buffer(3, stats_);
  d.write_buffer(4, targets ? targets->ignore_bits() : no_targets_);
}

void MaskReducer::record(const vk::raii::CommandBuffer& cmd) {
  const int target_count = targets_ ? targets_->capacity() : 0;
  if (renderer_.max_target() >= target_count)
    throw std::invalid_argument("mask reducer: a hypothesis names target " +
                                std::to_string(renderer_.max_target()) + " but there are only " +
                                std::to_string(target_count) + " target masks");
  const auto& opt = renderer_.options();
  count_ = renderer_.batch_size();
  const gpu::ReducePush push{glm::ivec4(opt.width, opt.height, count_, target_count)};
  kernel_.dispatch(cmd, &push, uint32_t(count_));
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eHost, A::eHostRead);
}

std::vector<MaskStats> MaskReducer::results() const {
  stats_.invalidate();
  const auto gpu_stats = stats_.mapped<const gpu::MaskStatsGpu>();
  std::vector<MaskStats> out(count_);
  for (int i = 0; i < count_; ++i) out[i] = from_gpu(gpu_stats[i]);
  return out;
}

}  // namespace posefree
