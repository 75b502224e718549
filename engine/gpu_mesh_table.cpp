#include "engine/gpu_mesh_table.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

#include "engine/silhouette_order.h"

namespace posefree {

bool GpuMeshTable::within_loop_budget(const vulkan::Context& ctx, int i) const {
  return !ctx.is_cpu_device() ||
         (vertex_count(i) <= kCpuDeviceMaxMeshElements && triangle_count(i) <= kCpuDeviceMaxMeshElements);
}

void GpuMeshTable::check_loop_budget(const vulkan::Context& ctx, std::span<const int> meshes,
                                     const char* pass) const {
  for (const int i : meshes) {
    if (within_loop_budget(ctx, i)) continue;
    throw std::invalid_argument(fmt::format(
        "{}: mesh '{}' has {} triangles and {} vertices; on a CPU Vulkan device (lavapipe) the "
        "compute passes draw meshes of at most {} exactly (llvmpipe stops shader loops after "
        "65,535 iterations; docs/engine.md, \"Limits\"): in posefree render use --raster pipeline, "
        "elsewhere a simplified mesh of the object (e.g. meshoptimizer's, or MeshLab's quadric "
        "decimation)",
        pass, name(i), triangle_count(i), vertex_count(i), kCpuDeviceMaxMeshElements));
  }
}

namespace {

template <typename T>
std::span<const std::byte> bytes_of(const std::vector<T>& v) {
  return std::as_bytes(std::span<const T>(v));
}

template <typename T>
void append(std::vector<T>& to, const std::vector<T>& from) {
  to.insert(to.end(), from.begin(), from.end());
}

uint64_t next_mesh_id() {
  static std::atomic<uint64_t> next{1};
  return next++;
}

// Texel c of an axis of `from` texels sampled at the centre of texel i of `to`: source coordinate
// (i + 0.5) from / to - 0.5 = ((2i + 1) from - to) / (2 to), kept exact as a fraction so that
// equal sizes copy texels unchanged. Returns the lower texel (wrapped) and the weight of the next.
struct Tap {
  int lower, upper;
  float weight;
};
Tap tap(int i, int from, int to) {
  const int64_t numerator = int64_t(2 * i + 1) * from - to, denominator = 2 * int64_t(to);
  const int64_t floor = numerator >= 0 ? numerator / denominator
                                       : -((-numerator + denominator - 1) / denominator);
  const auto wrap = [from](int64_t c) { return int(((c % from) + from) % from); };
  return {wrap(floor), wrap(floor + 1), float(numerator - floor * denominator) / float(denominator)};
}

// `texture` resampled to width x height as the renderer's sampler (bilinear, repeat) reads it at
// each new texel's centre; an unchanged copy at its own size.
Texture resample(const Texture& texture, int width, int height) {
  Texture out{width, height, std::vector<uint8_t>(size_t(width) * height * 4)};
  for (int y = 0; y < height; ++y) {
    const Tap ty = tap(y, texture.height, height);
    for (int x = 0; x < width; ++x) {
      const Tap tx = tap(x, texture.width, width);
      const auto at = [&](int row, int column, int c) {
        return float(texture.rgba[(size_t(row) * texture.width + column) * 4 + c]);
      };
      for (int c = 0; c < 4; ++c) {
        const float top = at(ty.lower, tx.lower, c) * (1 - tx.weight) + at(ty.lower, tx.upper, c) * tx.weight;
        const float bottom = at(ty.upper, tx.lower, c) * (1 - tx.weight) + at(ty.upper, tx.upper, c) * tx.weight;
        out.rgba[(size_t(y) * width + x) * 4 + c] =
            uint8_t(std::lround(top * (1 - ty.weight) + bottom * ty.weight));
      }
    }
  }
  return out;
}

// The layers of the table's texture array (see the header for the rule).
std::vector<Texture> texture_layers(std::span<const Mesh> meshes) {
  int width = 0, height = 0;
  for (const Mesh& m : meshes)
    if (m.has_texture()) {
      width = std::max(width, m.texture.width);
      height = std::max(height, m.texture.height);
    }
  std::vector<Texture> layers;
  for (const Mesh& m : meshes)
    if (m.has_texture()) layers.push_back(resample(m.texture, width, height));
  if (layers.empty()) layers.push_back(Texture{1, 1, {255, 255, 255, 255}});  // never sampled
  return layers;
}

void check_range(const vulkan::Context& ctx, size_t bytes, const std::string& what) {
  const vk::DeviceSize limit = ctx.limits().maxStorageBufferRange;
  if (bytes > limit)
    throw vulkan::VulkanError(what + " need " + vulkan::format_bytes(double(bytes)) +
                              " but the device allows storage buffers of " +
                              vulkan::format_bytes(double(limit)) + ": use fewer or smaller meshes");
}

}  // namespace

vulkan::Image upload_texture_layers(vulkan::Context& ctx, std::span<const Texture> layers,
                                    const std::string& what) {
  using vulkan::Buffer;
  const Texture& first = layers.front();
  const size_t layer_bytes = size_t(first.width) * first.height * 4;
  vulkan::Image image(ctx, vk::Format::eR8G8B8A8Unorm, uint32_t(first.width), uint32_t(first.height),
                      vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst, what,
                      uint32_t(layers.size()), true);
  Buffer staging(ctx, layer_bytes * layers.size(), vk::BufferUsageFlagBits::eTransferSrc,
                 Buffer::Memory::kHostWrite, what + " staging");
  for (size_t i = 0; i < layers.size(); ++i)
    std::memcpy(staging.mapped<uint8_t>().data() + i * layer_bytes, layers[i].rgba.data(), layer_bytes);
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
                                                 .mipLevel = 0, .baseArrayLayer = 0,
                                                 .layerCount = uint32_t(layers.size())},
                            .imageExtent = {uint32_t(first.width), uint32_t(first.height), 1}});
    vulkan::image_barrier(cmd, image, vk::ImageLayout::eTransferDstOptimal,
                          vk::ImageLayout::eShaderReadOnlyOptimal, S::eCopy, A::eTransferWrite,
                          S::eComputeShader, A::eShaderSampledRead);
  });
  return image;
}

GpuMeshTable::GpuMeshTable(vulkan::Context& ctx, const Mesh& mesh)
    : GpuMeshTable(ctx, std::span<const Mesh>(&mesh, 1)) {}

GpuMeshTable::GpuMeshTable(vulkan::Context& ctx, std::span<const Mesh> meshes) : id_(next_mesh_id()) {
  if (meshes.empty()) throw std::invalid_argument("mesh table: no meshes (a table holds at least one)");
  std::vector<glm::vec3> positions;
  std::vector<glm::vec4> shading;  // three texels per vertex (shading_vertices())
  std::vector<uint32_t> indices;
  for (size_t i = 0; i < meshes.size(); ++i) {
    const Mesh& mesh = meshes[i];
    try {
      validate_mesh(mesh);
    } catch (const MeshError& e) {
      throw MeshError(fmt::format("mesh table entry {} of {}: {}", i, meshes.size(), e.what()));
    }
    if (positions.size() + mesh.vertex_count() > UINT32_MAX || indices.size() + mesh.indices.size() > UINT32_MAX)
      throw std::invalid_argument("mesh table: more than 2^32 vertices or indices at mesh '" + mesh.name + "'");
    entries_.push_back({.first_vertex = uint32_t(positions.size()),
                        .vertex_count = uint32_t(mesh.vertex_count()),
                        .first_index = uint32_t(indices.size()),
                        .triangle_count = uint32_t(mesh.triangle_count()),
                        .textured = mesh.has_texture() ? 1u : 0u,
                        .texture_layer = mesh.has_texture() ? uint32_t(texture_layers_++) : 0u,
                        .closed_surface = is_closed_surface(mesh) ? 1u : 0u});
    names_.push_back(mesh.name);
    name_ += (i ? "+" : "") + mesh.name;
    max_vertex_count_ = std::max(max_vertex_count_, mesh.vertex_count());
    max_triangle_count_ = std::max(max_triangle_count_, mesh.triangle_count());
    append(positions, mesh.positions);
    for (size_t v = 0; v < mesh.vertex_count(); ++v) {
      const glm::vec2 uv = mesh.has_texture() ? mesh.texcoords[v] : glm::vec2(0);
      shading.emplace_back(mesh.positions[v], uv.x);
      shading.emplace_back(mesh.normals[v], uv.y);
      shading.emplace_back(mesh.colors[v], 0.0f);
    }
    append(indices, mesh.indices);
  }
  vertex_count_ = positions.size();
  index_count_ = uint32_t(indices.size());
  const std::string what = "mesh table '" + name_ + "'";
  check_range(ctx, positions.size() * sizeof(glm::vec3), what + " positions");
  check_range(ctx, indices.size() * sizeof(uint32_t), what + " indices");

  using U = vk::BufferUsageFlagBits;
  // Positions: storage for the compute passes, vertex/index for the fixed-function rasteriser;
  // the shading vertices uniform texel for the shading passes (engine/mesh_shading.h); the
  // triangle records below for the passes that loop over triangles or shade.
  positions_ = vulkan::upload_buffer(ctx, bytes_of(positions), U::eVertexBuffer | U::eStorageBuffer,
                                     what + " positions");
  shading_vertices_ = vulkan::upload_buffer(ctx, bytes_of(shading), U::eUniformTexelBuffer,
                                            what + " shading vertices");
  indices_ = vulkan::upload_buffer(
      ctx, bytes_of(indices), U::eIndexBuffer | U::eStorageBuffer,
      what + " indices");
  mesh_entries_ = vulkan::upload_buffer(ctx, bytes_of(entries_), U::eStorageBuffer, what + " entries");
  texture_ = upload_texture_layers(ctx, texture_layers(meshes), what + " texture");
  max_texels_ = ctx.limits().maxTexelBufferElements;
  if (triangle_count() <= max_texels_) {
    std::vector<glm::uvec4> triangles(triangle_count());
    for (size_t t = 0; t < triangles.size(); ++t)
      triangles[t] = glm::uvec4(indices[3 * t], indices[3 * t + 1], indices[3 * t + 2], 0u);
    triangles_ = vulkan::upload_buffer(ctx, bytes_of(triangles), U::eUniformTexelBuffer, what + " triangles");
    triangle_view_ = vulkan::texel_view(ctx, triangles_, vk::Format::eR32G32B32A32Uint);
    std::vector<glm::uvec4> silhouette_order(triangles.size());
    for (size_t i = 0; i < meshes.size(); ++i) {
      const size_t first = entries_[i].first_index / 3;
      const std::vector<uint32_t> order = silhouette_triangle_order(meshes[i]);
      for (size_t t = 0; t < order.size(); ++t) silhouette_order[first + t] = triangles[first + order[t]];
    }
    silhouette_triangles_ = vulkan::upload_buffer(ctx, bytes_of(silhouette_order), U::eUniformTexelBuffer,
                                                  what + " silhouette triangles");
    silhouette_triangle_view_ = vulkan::texel_view(ctx, silhouette_triangles_, vk::Format::eR32G32B32A32Uint);
  }
}

vk::BufferView GpuMeshTable::checked_texels(const vk::raii::BufferView& view) const {
  if (!*view)
    throw vulkan::VulkanError(fmt::format(
        "mesh table '{}' holds {} triangles but the device reads at most {} through a texel buffer: "
        "use fewer or smaller meshes (a LOD)", name_, triangle_count(), max_texels_));
  return *view;
}

vk::BufferView GpuMeshTable::triangle_texels() const { return checked_texels(triangle_view_); }

vk::BufferView GpuMeshTable::silhouette_triangle_texels() const { return checked_texels(silhouette_triangle_view_); }

vk::DeviceSize GpuMeshTable::memory_bytes() const {
  return positions_.size() + shading_vertices_.size() + indices_.size() + triangles_.size() +
         silhouette_triangles_.size() + mesh_entries_.size() + texture_.memory_size();
}

}  // namespace posefree
