#include "engine/target_masks.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/mask_stats.h"
#include "engine/shader_library.h"
#include "shaders/gpu_layouts.h"

namespace posefree {
namespace {
using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
using DT = vk::DescriptorType;

}  // namespace

TargetMasks::TargetMasks(vulkan::Context& ctx, int width, int height, int capacity)
    : ctx_(ctx), width_(width), height_(height), capacity_(capacity) {
  if (width <= 0 || height <= 0 || capacity <= 0)
    throw std::invalid_argument("target masks: width, height and capacity must be positive");
  pixels_ = vulkan::Buffer(ctx, vk::DeviceSize(width) * height * capacity,
                           vk::BufferUsageFlagBits::eStorageBuffer | vk::BufferUsageFlagBits::eTransferDst,
                           vulkan::Buffer::Memory::kDevice,
                           "target masks (" + std::to_string(capacity) + " at " +
                               std::to_string(width) + "x" + std::to_string(height) + ")");
  bits_ = vulkan::Buffer(ctx, vk::DeviceSize(words_per_row()) * height * capacity * sizeof(uint32_t),
                         vk::BufferUsageFlagBits::eStorageBuffer | vk::BufferUsageFlagBits::eTransferDst,
                         vulkan::Buffer::Memory::kDevice, "target bit masks");
  ignore_bits_ = vulkan::Buffer(ctx, bits_.size(),
                                vk::BufferUsageFlagBits::eStorageBuffer | vk::BufferUsageFlagBits::eTransferDst,
                                vulkan::Buffer::Memory::kDevice, "target ignore regions");
  pack_ = vulkan::ComputeKernel(ctx, shaders::pack_masks_comp(), {DT::eStorageBuffer, DT::eStorageBuffer},
                                sizeof(gpu::PackPush));
  pack_.descriptors().write_buffer(0, pixels_);
  pack_.descriptors().write_buffer(1, bits_);
}

void TargetMasks::check_slots(int first_slot, int count) const {
  if (first_slot < 0 || count < 0 || first_slot + count > capacity_)
    throw std::invalid_argument("target masks: slots " + std::to_string(first_slot) + ".." +
                                std::to_string(first_slot + count - 1) + " outside the set of " +
                                std::to_string(capacity_));
}

void TargetMasks::upload(int first_slot, std::span<const uint8_t> masks, std::span<const uint8_t> ignore) {
  const size_t per_mask = size_t(width_) * height_;
  if (masks.empty() || masks.size() % per_mask != 0)
    throw std::invalid_argument("target masks: upload of " + std::to_string(masks.size()) +
                                " bytes is not a whole number of " + std::to_string(width_) + "x" +
                                std::to_string(height_) + " masks");
  if (!ignore.empty() && ignore.size() != masks.size())
    throw std::invalid_argument("target masks: " + std::to_string(ignore.size()) + " bytes of ignore regions for " +
                                std::to_string(masks.size()) + " bytes of masks");
  const int count = int(masks.size() / per_mask);
  check_slots(first_slot, count);
  vulkan::upload_into(ctx_, pixels_, first_slot * per_mask, std::as_bytes(masks));
  const vk::DeviceSize offset = vk::DeviceSize(first_slot) * height_ * words_per_row() * sizeof(uint32_t);
  const auto bits = pack_mask_bits(masks, width_, height_, count);
  vulkan::upload_into(ctx_, bits_, offset, std::as_bytes(std::span(bits)));
  std::vector<uint8_t> ignored(masks.size(), 0);  // a target pixel is never ignored
  for (size_t i = 0; i < ignore.size(); ++i) ignored[i] = ignore[i] && !masks[i];
  const auto ignore_bits = pack_mask_bits(ignored, width_, height_, count);
  vulkan::upload_into(ctx_, ignore_bits_, offset, std::as_bytes(std::span(ignore_bits)));
}

void TargetMasks::record_store(const vk::raii::CommandBuffer& cmd, const BatchRenderer& renderer,
                               int first_slot) {
  const auto& opt = renderer.options();
  if (opt.width != width_ || opt.height != height_)
    throw std::invalid_argument("target masks: renderer is " + std::to_string(opt.width) + "x" +
                                std::to_string(opt.height) + " but targets are " +
                                std::to_string(width_) + "x" + std::to_string(height_));
  check_slots(first_slot, renderer.batch_size());
  auto it = std::find_if(stores_.begin(), stores_.end(),
                         [&](const auto& s) { return s.first == renderer.id(); });
  if (it == stores_.end())
    it = stores_.insert(stores_.end(),
                        {renderer.id(), std::make_unique<ImageExporter>(ctx_, renderer, pixels_)});
  // Earlier reductions may still read the slots being overwritten.
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageRead, S::eComputeShader,
                         A::eShaderStorageWrite);
  it->second->record(cmd, first_slot);
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eComputeShader,
                         A::eShaderStorageRead | A::eShaderStorageWrite);
  const int count = renderer.batch_size();
  // A rendered target is the whole silhouette: nothing of it is ignored.
  const vk::DeviceSize slot_bytes = vk::DeviceSize(height_) * words_per_row() * sizeof(uint32_t);
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageRead, S::eAllTransfer, A::eTransferWrite);
  cmd.fillBuffer(ignore_bits_.handle(), first_slot * slot_bytes, count * slot_bytes, 0u);
  vulkan::memory_barrier(cmd, S::eAllTransfer, A::eTransferWrite, S::eComputeShader, A::eShaderStorageRead);
  const gpu::PackPush push{glm::ivec4(width_, height_, words_per_row(), first_slot), glm::ivec4(count, 0, 0, 0)};
  const uint32_t words = uint32_t(count) * height_ * words_per_row();
  pack_.dispatch(cmd, &push, (words + 63) / 64);
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eComputeShader,
                         A::eShaderStorageRead);
}

}  // namespace posefree
