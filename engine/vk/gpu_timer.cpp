#include "engine/vk/gpu_timer.h"

#include <stdexcept>

namespace posefree::vulkan {

GpuTimer::GpuTimer(const Context& ctx, std::vector<std::string> phases, int max_marks)
    : ctx_(ctx), phases_(std::move(phases)), totals_(phases_.size(), 0.0), max_marks_(max_marks),
      period_ns_(ctx.limits().timestampPeriod) {
  if (!ctx.limits().timestampComputeAndGraphics)
    throw VulkanError("GPU timer: this device cannot write timestamps on its queue");
  pool_ = vk::raii::QueryPool(ctx.device(), vk::QueryPoolCreateInfo{
                                                .queryType = vk::QueryType::eTimestamp,
                                                .queryCount = uint32_t(max_marks + 1)});
}

void GpuTimer::begin(const vk::raii::CommandBuffer& cmd) {
  marked_phases_.clear();
  cmd.resetQueryPool(*pool_, 0, uint32_t(max_marks_ + 1));
  cmd.writeTimestamp2(vk::PipelineStageFlagBits2::eAllCommands, *pool_, 0);
}

void GpuTimer::mark(const vk::raii::CommandBuffer& cmd, int phase) {
  if (phase < 0 || phase >= int(phases_.size()))
    throw std::out_of_range("GPU timer: no phase " + std::to_string(phase));
  if (int(marked_phases_.size()) >= max_marks_)
    throw std::length_error("GPU timer: more than " + std::to_string(max_marks_) +
                            " marks in one submission");
  marked_phases_.push_back(phase);
  cmd.writeTimestamp2(vk::PipelineStageFlagBits2::eAllCommands, *pool_,
                      uint32_t(marked_phases_.size()));
}

void GpuTimer::collect() {
  if (marked_phases_.empty()) return;
  const auto [result, stamps] = pool_.getResults<uint64_t>(
      0, uint32_t(marked_phases_.size() + 1), (marked_phases_.size() + 1) * sizeof(uint64_t),
      sizeof(uint64_t), vk::QueryResultFlagBits::e64 | vk::QueryResultFlagBits::eWait);
  if (result != vk::Result::eSuccess) throw VulkanError("GPU timer: timestamps not available");
  for (size_t i = 0; i < marked_phases_.size(); ++i)
    totals_[marked_phases_[i]] += double(stamps[i + 1] - stamps[i]) * period_ns_ * 1e-9;
  marked_phases_.clear();
}

void GpuTimer::clear_totals() { totals_.assign(phases_.size(), 0.0); }

}  // namespace posefree::vulkan
