#include "engine/mesh_shading.h"

#include <algorithm>

#include <fmt/format.h>

namespace posefree {
namespace {

// The texel formats of shade.glsl's texel buffers: one float or index per texel, the formats
// every Vulkan device must read as uniform texel buffers (the specification's mandatory formats),
// so the table's arrays are viewed as they are.
constexpr std::array<vk::Format, 4> kFormats{vk::Format::eR32Sfloat, vk::Format::eR32Sfloat,
                                             vk::Format::eR32Sfloat, vk::Format::eR32Sfloat};
// Then the triangles (the table's own RGBA32_UINT view), the texture array and the mesh entries.
static_assert(kFormats.size() + 3 == MeshShadingBindings::kCount);

}  // namespace

void MeshShadingBindings::append_types(std::vector<vk::DescriptorType>& types) {
  using DT = vk::DescriptorType;
  types.insert(types.end(), kFormats.size() + 1, DT::eUniformTexelBuffer);
  types.insert(types.end(), {DT::eCombinedImageSampler, DT::eStorageBuffer});
}

MeshShadingBindings::MeshShadingBindings(const vulkan::Context& ctx, uint32_t first)
    : ctx_(&ctx),
      first_(first),
      albedo_sampler_(ctx.device(), vk::SamplerCreateInfo{
                                        .magFilter = vk::Filter::eLinear,
                                        .minFilter = vk::Filter::eLinear,
                                        .addressModeU = vk::SamplerAddressMode::eRepeat,
                                        .addressModeV = vk::SamplerAddressMode::eRepeat,
                                        .maxLod = 0.0f}) {}

void MeshShadingBindings::bind(vulkan::DescriptorSet& d, const GpuMeshTable& meshes) {
  if (bound_mesh_id_ == meshes.id()) return;
  const std::array<const vulkan::Buffer*, 4> buffers{&meshes.positions(), &meshes.normals(),
                                                     &meshes.colors(), &meshes.texcoords()};
  // Positions are the largest float array (three per vertex).
  const uint32_t texels = ctx_->limits().maxTexelBufferElements;
  const uint64_t needed = 3 * uint64_t(meshes.vertex_count());
  if (needed > texels)
    throw vulkan::VulkanError(fmt::format(
        "shading mesh table '{}' needs texel buffers of {} values but the device allows {}: "
        "use fewer or smaller meshes (a LOD) for images and states",
        meshes.name(), needed, texels));
  views_.clear();
  for (size_t k = 0; k < buffers.size(); ++k) {
    views_.push_back(vulkan::texel_view(*ctx_, *buffers[k], kFormats[k]));
    d.write_texel_buffer(first_ + uint32_t(k), *views_.back());
  }
  d.write_texel_buffer(first_ + 4, meshes.triangle_texels());
  d.write_image(first_ + 5, meshes.texture().view(), *albedo_sampler_,
                vk::ImageLayout::eShaderReadOnlyOptimal);
  d.write_buffer(first_ + 6, meshes.mesh_entries());
  bound_mesh_id_ = meshes.id();
}

}  // namespace posefree
