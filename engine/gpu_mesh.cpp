#include "engine/gpu_mesh.h"

#include <atomic>
#include <cstring>

namespace posefree {
namespace {

template <typename T>
std::span<const std::byte> bytes_of(const std::vector<T>& v) {
  return std::as_bytes(std::span<const T>(v));
}

}  // namespace

vulkan::Image upload_texture(vulkan::Context& ctx, const Texture& texture, const std::string& what) {
  using vulkan::Buffer;
  vulkan::Image image(ctx, vk::Format::eR8G8B8A8Unorm, uint32_t(texture.width),
                      uint32_t(texture.height),
                      vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst, what);
  Buffer staging(ctx, texture.rgba.size(), vk::BufferUsageFlagBits::eTransferSrc,
                 Buffer::Memory::kHostWrite, what + " staging");
  std::memcpy(staging.mapped<uint8_t>().data(), texture.rgba.data(), texture.rgba.size());
  staging.flush();
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    using S = vk::PipelineStageFlagBits2;
    using A = vk::AccessFlagBits2;
    vulkan::image_barrier(cmd, image, vk::ImageLayout::eUndefined,
                          vk::ImageLayout::eTransferDstOptimal, S::eNone, A::eNone, S::eCopy,
                          A::eTransferWrite);
    cmd.copyBufferToImage(
        staging.handle(), image.handle(), vk::ImageLayout::eTransferDstOptimal,
        vk::BufferImageCopy{.imageSubresource = {.aspectMask = vk::ImageAspectFlagBits::eColor,
                                                 .mipLevel = 0, .baseArrayLayer = 0, .layerCount = 1},
                            .imageExtent = {uint32_t(texture.width), uint32_t(texture.height), 1}});
    vulkan::image_barrier(cmd, image, vk::ImageLayout::eTransferDstOptimal,
                          vk::ImageLayout::eShaderReadOnlyOptimal, S::eCopy, A::eTransferWrite,
                          S::eComputeShader, A::eShaderSampledRead);
  });
  return image;
}

namespace {
uint64_t next_mesh_id() {
  static std::atomic<uint64_t> next{1};
  return next++;
}
}  // namespace

GpuMesh::GpuMesh(vulkan::Context& ctx, const Mesh& mesh) : name_(mesh.name), id_(next_mesh_id()) {
  validate_mesh(mesh);
  using U = vk::BufferUsageFlagBits;
  const std::string what = "mesh '" + mesh.name + "'";
  index_count_ = uint32_t(mesh.indices.size());
  vertex_count_ = mesh.vertex_count();
  // Storage for the compute passes, vertex/index for the fixed-function rasteriser.
  const auto vertex = U::eVertexBuffer | U::eStorageBuffer;
  positions_ = vulkan::upload_buffer(ctx, bytes_of(mesh.positions), vertex, what + " positions");
  normals_ = vulkan::upload_buffer(ctx, bytes_of(mesh.normals), vertex, what + " normals");
  colors_ = vulkan::upload_buffer(ctx, bytes_of(mesh.colors), vertex, what + " colours");
  // Untextured meshes get zero texcoords and a white texture, so one shader serves both.
  const std::vector<glm::vec2> uv = mesh.has_texture()
                                        ? mesh.texcoords
                                        : std::vector<glm::vec2>(mesh.vertex_count(), glm::vec2(0));
  texcoords_ = vulkan::upload_buffer(ctx, bytes_of(uv), vertex, what + " texcoords");
  indices_ = vulkan::upload_buffer(ctx, bytes_of(mesh.indices), U::eIndexBuffer | U::eStorageBuffer,
                                   what + " indices");
  textured_ = mesh.has_texture();
  texture_ = upload_texture(ctx, mesh.has_texture() ? mesh.texture : Texture{1, 1, {255, 255, 255, 255}},
                            what + " texture");
}

vk::DeviceSize GpuMesh::memory_bytes() const {
  return positions_.size() + normals_.size() + colors_.size() + texcoords_.size() +
         indices_.size() + texture_.memory_size();
}

}  // namespace posefree
