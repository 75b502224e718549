// Pipelines with their descriptor set: compute kernels (one per compute shader, bound once to the
// resources they work on) and the shader-module helper the render pipelines use.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "engine/vk/resources.h"

namespace posefree::vulkan {

vk::raii::ShaderModule make_shader_module(const Context& ctx, std::span<const uint32_t> spirv);

// A descriptor set layout plus one descriptor set allocated from its own pool.
class DescriptorSet {
 public:
  DescriptorSet() = default;
  // `types[i]` is the descriptor type of binding i; `stages` those that read them.
  DescriptorSet(const Context& ctx, const std::vector<vk::DescriptorType>& types,
                vk::ShaderStageFlags stages);

  void write_buffer(uint32_t binding, const Buffer& buffer);
  void write_texel_buffer(uint32_t binding, vk::BufferView view);
  void write_image(uint32_t binding, vk::ImageView view, vk::Sampler sampler,
                   vk::ImageLayout layout);

  vk::DescriptorSetLayout layout() const { return *layout_; }
  vk::DescriptorSet set() const { return *set_; }

 private:
  const vk::raii::Device* device_ = nullptr;
  std::vector<vk::DescriptorType> types_;
  vk::raii::DescriptorSetLayout layout_{nullptr};
  vk::raii::DescriptorPool pool_{nullptr};
  vk::raii::DescriptorSet set_{nullptr};
};

// Values of a shader's specialisation constants: value i for `layout(constant_id = i)`, 32 bits
// each (a bool constant reads 0 or 1). The pipeline is compiled with them, so the code behind a
// false constant is not there at all. On llvmpipe, which runs both sides of every branch, that
// is how a condition known before the dispatch costs nothing (docs/engine.md, "Fewer fetches,
// and specialisation constants"); on other devices it spares a uniform branch. Empty: the
// shader's defaults.
using SpecConstants = std::vector<uint32_t>;

// One compute shader with its bindings and push constants, as one pipeline per variant (a set of
// specialisation constants); the variants share the bindings and the push constants.
class ComputeKernel {
 public:
  ComputeKernel() = default;
  ComputeKernel(const Context& ctx, std::span<const uint32_t> spirv,
                const std::vector<vk::DescriptorType>& bindings, uint32_t push_constant_bytes,
                const std::vector<SpecConstants>& variants = {SpecConstants{}});

  DescriptorSet& descriptors() { return descriptors_; }
  size_t variants() const { return pipelines_.size(); }
  // `variant` indexes the constructor's variants (std::out_of_range beyond them).
  void dispatch(const vk::raii::CommandBuffer& cmd, const void* push_constants, uint32_t groups_x,
                uint32_t groups_y = 1, uint32_t groups_z = 1, size_t variant = 0) const;
  // Group counts read by the device from `args` at `offset` (VkDispatchIndirectCommand).
  void dispatch_indirect(const vk::raii::CommandBuffer& cmd, const void* push_constants,
                         const Buffer& args, vk::DeviceSize offset = 0) const;

 private:
  void bind(const vk::raii::CommandBuffer& cmd, const void* push_constants, size_t variant) const;

  DescriptorSet descriptors_;
  uint32_t push_constant_bytes_ = 0;
  vk::raii::PipelineLayout layout_{nullptr};
  std::vector<vk::raii::Pipeline> pipelines_;
};

}  // namespace posefree::vulkan
