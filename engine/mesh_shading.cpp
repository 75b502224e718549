#include "engine/mesh_shading.h"

#include <fmt/format.h>

namespace posefree {

void MeshShadingBindings::append_types(std::vector<vk::DescriptorType>& types) {
  using DT = vk::DescriptorType;
  // Vertices, triangles, the texture array, the mesh entries.
  types.insert(types.end(), {DT::eUniformTexelBuffer, DT::eUniformTexelBuffer,
                             DT::eCombinedImageSampler, DT::eStorageBuffer});
}

std::vector<vulkan::SpecConstants> MeshShadingBindings::variants(const vulkan::SpecConstants& pass) {
  std::vector<vulkan::SpecConstants> all;
  for (uint32_t textured : {0u, 1u}) {
    all.push_back({textured});
    all.back().insert(all.back().end(), pass.begin(), pass.end());
  }
  return all;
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
  // Three texels per vertex (GpuMeshTable::shading_vertices()). RGBA32F is one of the formats
  // every Vulkan device must read as a uniform texel buffer.
  const uint32_t texels = ctx_->limits().maxTexelBufferElements;
  const uint64_t needed = 3 * uint64_t(meshes.vertex_count());
  if (needed > texels)
    throw vulkan::VulkanError(fmt::format(
        "shading mesh table '{}' needs a texel buffer of {} texels but the device allows {}: "
        "use fewer or smaller meshes (a LOD) for images and states",
        meshes.name(), needed, texels));
  vertex_view_ = vulkan::texel_view(*ctx_, meshes.shading_vertices(), vk::Format::eR32G32B32A32Sfloat);
  d.write_texel_buffer(first_, *vertex_view_);
  d.write_texel_buffer(first_ + 1, meshes.triangle_texels());
  d.write_image(first_ + 2, meshes.texture().view(), *albedo_sampler_,
                vk::ImageLayout::eShaderReadOnlyOptimal);
  d.write_buffer(first_ + 3, meshes.mesh_entries());
  bound_mesh_id_ = meshes.id();
}

}  // namespace posefree
