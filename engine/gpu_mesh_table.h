// A table of meshes in device memory that one batch draws together: every hypothesis names its
// mesh by index (Hypothesis::mesh), and one submission with one set of dispatches renders any mix
// (engine/batch_renderer.h). A table of one mesh is the common case and costs nothing extra.
//
// Layout: the meshes' positions and triangle indices are concatenated in table order, one buffer
// each; so are their shading vertices (below), and a small device buffer of
// MeshEntryGpu (shaders/gpu_layouts.h) says where each mesh's vertices and indices start. Indices
// stay local to their mesh (0 .. vertex_count(i) - 1): the fixed-function rasteriser passes the
// mesh's first vertex as drawIndexed's vertexOffset, the compute passes add it themselves.
// Untextured meshes get zero texcoords.
//
// Textures: lavapipe has no descriptor indexing, so the table holds one 2D array texture with one
// layer per textured mesh (untextured meshes take no layer and are never sampled). The layers
// share one size, the largest width by the largest height among the textured meshes. A texture of
// that size is uploaded as it is (so a mesh renders exactly as in a table of its own when its
// texture is the largest, or the only one); a smaller one is resampled up to it, each new texel
// being what the renderer's bilinear, repeating sampler reads from the original at that texel's
// centre. Memory: textured meshes x largest width x largest height x 4 bytes (a table without
// textures holds one 1x1 white layer), so textures of very different shapes cost more than their
// sum.
//
// The accessors without a mesh index describe the table as a whole: vertex_count(),
// triangle_count() and index_count() are sums over the meshes (the sizes of the concatenated
// buffers), textured() is whether any mesh is, name() the names joined by '+'. For a one-mesh
// table, what every caller before the table had, they are that mesh's own.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "engine/mesh.h"
#include "engine/vk/resources.h"
#include "shaders/gpu_layouts.h"

namespace posefree {

class GpuMeshTable {
 public:
  // One or more meshes, each checked by validate_mesh: throws MeshError naming the mesh and its
  // place in the table, std::invalid_argument for an empty span, vulkan::VulkanError when the
  // concatenated buffers exceed the device's storage-buffer range.
  GpuMeshTable(vulkan::Context& ctx, std::span<const Mesh> meshes);
  // The table of one mesh.
  GpuMeshTable(vulkan::Context& ctx, const Mesh& mesh);

  size_t size() const { return entries_.size(); }  // meshes
  // Mesh i (0 <= i < size(); std::out_of_range otherwise).
  const std::string& name(int i) const { return names_.at(size_t(i)); }
  size_t vertex_count(int i) const { return entry(i).vertex_count; }
  size_t triangle_count(int i) const { return entry(i).triangle_count; }
  bool textured(int i) const { return entry(i).textured != 0; }
  const gpu::MeshEntryGpu& entry(int i) const { return entries_.at(size_t(i)); }
  // Maxima over the meshes.
  size_t max_vertex_count() const { return max_vertex_count_; }
  size_t max_triangle_count() const { return max_triangle_count_; }
  // The whole table (see above).
  const std::string& name() const { return name_; }
  size_t vertex_count() const { return vertex_count_; }
  size_t triangle_count() const { return index_count_ / 3; }
  uint32_t index_count() const { return index_count_; }
  bool textured() const { return texture_layers_ > 0; }

  const vulkan::Buffer& positions() const { return positions_; }  // [vertex_count()] vec3
  // What the shading passes read of a vertex (shaders/shade.glsl), interleaved as three RGBA32F
  // texels per vertex in table order: (position, u), (normal, v), (colour, 0). One texel fetch
  // brings four of a vertex's 11 floats where separate R32 arrays took one each, and on llvmpipe
  // every fetch is a gather with its own address and bounds arithmetic (docs/engine.md, "Fewer
  // fetches, and specialisation constants"). The floats are the mesh's own, so the colours are
  // the same bytes.
  const vulkan::Buffer& shading_vertices() const { return shading_vertices_; }
  const vulkan::Buffer& indices() const { return indices_; }
  const vulkan::Buffer& mesh_entries() const { return mesh_entries_; }  // [size()] MeshEntryGpu
  // The triangles as an RGBA32_UINT uniform texel buffer, one texel (i0, i1, i2, 0) per triangle
  // in table order (mesh i's first is entry(i).first_index / 3), how the passes that loop over
  // triangles or shade read them: one fetch per triangle, and a texel fetch is a vector gather on
  // llvmpipe where a storage-buffer load is a loop over the SIMD lanes (docs/engine.md). Throws
  // vulkan::VulkanError, naming the sizes, when the table holds more triangles than the device's
  // maxTexelBufferElements (128M on lavapipe and desktop GPUs, 65,536 at the least).
  vk::BufferView triangle_texels() const;
  // The same texels, each mesh's in silhouette_triangle_order (engine/silhouette_order.h), for
  // the fused silhouette pass alone: the other passes write triangle ids, which must be the
  // mesh's own. entry(i).closed_surface says whether that pass may skip one winding of mesh i.
  vk::BufferView silhouette_triangle_texels() const;
  const vulkan::Image& texture() const { return texture_; }  // 2D array view, layers above
  vk::DeviceSize memory_bytes() const;
  // The compute passes that loop over a mesh's vertices and triangles (the compute rasteriser,
  // the fused silhouette statistics) draw meshes of up to kCpuDeviceMaxMeshElements vertices and
  // triangles exactly on a CPU device: llvmpipe ends any shader loop after 65,535 iterations
  // in all (Mesa's LP_MAX_TGSI_LOOP_ITERATIONS), and beyond about 500,000 triangles the passes
  // silently dropped triangles (docs/engine.md, "Limits"). Throws std::invalid_argument naming
  // the mesh, its size and what to use instead when one of `meshes` used by a batch is larger.
  void check_loop_budget(const vulkan::Context& ctx, std::span<const int> meshes,
                         const char* pass) const;
  // Whether mesh i is within that budget on `ctx` (always, off CPU devices).
  bool within_loop_budget(const vulkan::Context& ctx, int i) const;
  static constexpr size_t kCpuDeviceMaxMeshElements = 400000;

  // Unique for the process lifetime: renderers remember which table their descriptors point at
  // by this, not by address, since a new table can be allocated where a destroyed one was.
  uint64_t id() const { return id_; }

 private:
  std::string name_;
  uint64_t id_ = 0;
  std::vector<std::string> names_;
  std::vector<gpu::MeshEntryGpu> entries_;
  size_t vertex_count_ = 0, max_vertex_count_ = 0, max_triangle_count_ = 0;
  uint32_t index_count_ = 0;
  int texture_layers_ = 0;  // textured meshes
  vulkan::Buffer positions_, shading_vertices_, indices_, mesh_entries_;
  vulkan::Buffer triangles_;                     // [triangle_count()] uvec4, for triangle_view_
  vk::raii::BufferView triangle_view_{nullptr};  // null beyond the device's texel-buffer limit
  vulkan::Buffer silhouette_triangles_;          // [triangle_count()] uvec4, in silhouette order
  vk::raii::BufferView silhouette_triangle_view_{nullptr};
  uint32_t max_texels_ = 0;
  vulkan::Image texture_;

  vk::BufferView checked_texels(const vk::raii::BufferView& view) const;
};

// Uploads RGBA8 textures of one size as the layers of a 2D array image with an array view
// (sampled, left in SHADER_READ_ONLY_OPTIMAL layout).
vulkan::Image upload_texture_layers(vulkan::Context& ctx, std::span<const Texture> layers,
                                    const std::string& what);

}  // namespace posefree
