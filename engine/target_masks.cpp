#include "engine/target_masks.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace posefree {
namespace {
using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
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
}

void TargetMasks::check_slots(int first_slot, int count) const {
  if (first_slot < 0 || count < 0 || first_slot + count > capacity_)
    throw std::invalid_argument("target masks: slots " + std::to_string(first_slot) + ".." +
                                std::to_string(first_slot + count - 1) + " outside the set of " +
                                std::to_string(capacity_));
}

void TargetMasks::upload(int first_slot, std::span<const uint8_t> masks) {
  const size_t per_mask = size_t(width_) * height_;
  if (masks.empty() || masks.size() % per_mask != 0)
    throw std::invalid_argument("target masks: upload of " + std::to_string(masks.size()) +
                                " bytes is not a whole number of " + std::to_string(width_) + "x" +
                                std::to_string(height_) + " masks");
  check_slots(first_slot, int(masks.size() / per_mask));
  vulkan::upload_into(ctx_, pixels_, first_slot * per_mask, std::as_bytes(masks));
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
}

}  // namespace posefree
