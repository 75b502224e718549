#include "engine/vk/pipelines.h"

#include <stdexcept>

namespace posefree::vulkan {

vk::raii::ShaderModule make_shader_module(const Context& ctx, std::span<const uint32_t> spirv) {
  return vk::raii::ShaderModule(
      ctx.device(), vk::ShaderModuleCreateInfo{.codeSize = spirv.size_bytes(), .pCode = spirv.data()});
}

DescriptorSet::DescriptorSet(const Context& ctx, const std::vector<vk::DescriptorType>& types,
                             vk::ShaderStageFlags stages)
    : device_(&ctx.device()), types_(types) {
  std::vector<vk::DescriptorSetLayoutBinding> bindings;
  std::vector<vk::DescriptorPoolSize> sizes;
  for (uint32_t i = 0; i < types.size(); ++i) {
    bindings.push_back({.binding = i, .descriptorType = types[i], .descriptorCount = 1,
                        .stageFlags = stages});
    sizes.push_back({.type = types[i], .descriptorCount = 1});
  }
  layout_ = vk::raii::DescriptorSetLayout(
      ctx.device(), vk::DescriptorSetLayoutCreateInfo{}.setBindings(bindings));
  pool_ = vk::raii::DescriptorPool(
      ctx.device(),
      vk::DescriptorPoolCreateInfo{.flags = vk::DescriptorPoolCreateFlagBits::eFreeDescriptorSet,
                                   .maxSets = 1}
          .setPoolSizes(sizes));
  const vk::DescriptorSetLayout layout = *layout_;
  set_ = std::move(vk::raii::DescriptorSets(
      ctx.device(), vk::DescriptorSetAllocateInfo{.descriptorPool = *pool_,
                                                  .descriptorSetCount = 1,
                                                  .pSetLayouts = &layout})[0]);
}

void DescriptorSet::write_buffer(uint32_t binding, const Buffer& buffer) {
  const vk::DescriptorBufferInfo info{.buffer = buffer.handle(), .offset = 0, .range = VK_WHOLE_SIZE};
  device_->updateDescriptorSets(
      vk::WriteDescriptorSet{.dstSet = *set_, .dstBinding = binding, .descriptorCount = 1,
                             .descriptorType = types_.at(binding), .pBufferInfo = &info},
      {});
}

void DescriptorSet::write_texel_buffer(uint32_t binding, vk::BufferView view) {
  device_->updateDescriptorSets(
      vk::WriteDescriptorSet{.dstSet = *set_, .dstBinding = binding, .descriptorCount = 1,
                             .descriptorType = types_.at(binding), .pTexelBufferView = &view},
      {});
}

void DescriptorSet::write_image(uint32_t binding, vk::ImageView view, vk::Sampler sampler,
                                vk::ImageLayout layout) {
  const vk::DescriptorImageInfo info{.sampler = sampler, .imageView = view, .imageLayout = layout};
  device_->updateDescriptorSets(
      vk::WriteDescriptorSet{.dstSet = *set_, .dstBinding = binding, .descriptorCount = 1,
                             .descriptorType = types_.at(binding), .pImageInfo = &info},
      {});
}

ComputeKernel::ComputeKernel(const Context& ctx, std::span<const uint32_t> spirv,
                             const std::vector<vk::DescriptorType>& bindings,
                             uint32_t push_constant_bytes, const std::vector<SpecConstants>& variants)
    : descriptors_(ctx, bindings, vk::ShaderStageFlagBits::eCompute),
      push_constant_bytes_(push_constant_bytes) {
  if (variants.empty()) throw std::invalid_argument("compute kernel: no variants (give at least {})");
  const vk::PushConstantRange push{.stageFlags = vk::ShaderStageFlagBits::eCompute, .offset = 0,
                                   .size = push_constant_bytes};
  const vk::DescriptorSetLayout set_layout = descriptors_.layout();
  layout_ = vk::raii::PipelineLayout(
      ctx.device(), vk::PipelineLayoutCreateInfo{.setLayoutCount = 1,
                                                 .pSetLayouts = &set_layout,
                                                 .pushConstantRangeCount = push_constant_bytes ? 1u : 0u,
                                                 .pPushConstantRanges = &push});
  const auto module = make_shader_module(ctx, spirv);
  for (const SpecConstants& constants : variants) {
    std::vector<vk::SpecializationMapEntry> entries;
    for (uint32_t i = 0; i < constants.size(); ++i)
      entries.push_back({.constantID = i, .offset = uint32_t(i * sizeof(uint32_t)), .size = sizeof(uint32_t)});
    const vk::SpecializationInfo specialization{.mapEntryCount = uint32_t(entries.size()),
                                                .pMapEntries = entries.data(),
                                                .dataSize = constants.size() * sizeof(uint32_t),
                                                .pData = constants.data()};
    pipelines_.emplace_back(
        ctx.device(), nullptr,
        vk::ComputePipelineCreateInfo{
            .stage = {.stage = vk::ShaderStageFlagBits::eCompute, .module = *module, .pName = "main",
                      .pSpecializationInfo = constants.empty() ? nullptr : &specialization},
            .layout = *layout_});
  }
}

void ComputeKernel::bind(const vk::raii::CommandBuffer& cmd, const void* push_constants,
                         size_t variant) const {
  cmd.bindPipeline(vk::PipelineBindPoint::eCompute, *pipelines_.at(variant));
  cmd.bindDescriptorSets(vk::PipelineBindPoint::eCompute, *layout_, 0, descriptors_.set(), {});
  if (push_constant_bytes_)
    cmd.pushConstants<uint8_t>(*layout_, vk::ShaderStageFlagBits::eCompute, 0,
                               {push_constant_bytes_, static_cast<const uint8_t*>(push_constants)});
}

void ComputeKernel::dispatch(const vk::raii::CommandBuffer& cmd, const void* push_constants,
                             uint32_t groups_x, uint32_t groups_y, uint32_t groups_z,
                             size_t variant) const {
  bind(cmd, push_constants, variant);
  cmd.dispatch(groups_x, groups_y, groups_z);
}

void ComputeKernel::dispatch_indirect(const vk::raii::CommandBuffer& cmd, const void* push_constants,
                                      const Buffer& args, vk::DeviceSize offset) const {
  bind(cmd, push_constants, 0);
  cmd.dispatchIndirect(args.handle(), offset);
}

}  // namespace posefree::vulkan
