// What a pass that shades a hypothesis' visible triangle (shaders/shade.glsl) binds: the mesh
// table's shading vertices and triangles, its texture array and its mesh entries, at kCount
// consecutive bindings from the pass's SHADE_FIRST_BINDING. The image exporter and the state
// composer both shade through it, so their colours are the same bytes.
//
// The vertices and triangles are bound as uniform texel buffers (an RGBA32F view of the table's
// interleaved shading vertices, and its RGBA32UI triangle records), not storage buffers: the
// shading passes fetch a triangle and its three vertices per pixel, and llvmpipe turns a texel
// fetch into one vector gather where a storage-buffer load is a loop over the SIMD lanes with a
// branch per lane and component (docs/engine.md, "The state pass"). The values are the same
// floats either way.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "engine/gpu_mesh_table.h"
#include "engine/vk/pipelines.h"

namespace posefree {

// Workgroups along a raster side of `pixels` pixels for a shading pass: one per kShadeBlock
// (gpu_layouts.h), each walking its block in 8 x 8 tiles.
inline uint32_t shade_blocks(int pixels) {
  return (uint32_t(pixels) + gpu::kShadeBlock - 1) / gpu::kShadeBlock;
}

class MeshShadingBindings {
 public:
  static constexpr uint32_t kCount = 4;
  // Appends the descriptor types of the kCount bindings, in shade.glsl's order.
  static void append_types(std::vector<vk::DescriptorType>& types);

  // The pipeline variants of a pass that shades: shade.glsl's specialisation constant 0 (the
  // table holds a textured mesh) followed by the pass's own constants `pass` (its constants 1,
  // 2, ...), untextured as variant 0 and textured as variant 1. variant() picks one for a table.
  static std::vector<vulkan::SpecConstants> variants(const vulkan::SpecConstants& pass);
  static size_t variant(const GpuMeshTable& meshes) { return meshes.textured() ? 1 : 0; }

  // The bindings start at `first` (the pass's SHADE_FIRST_BINDING).
  MeshShadingBindings(const vulkan::Context& ctx, uint32_t first);

  // Points the bindings of `d` at `meshes`; a no-op when they already point there. Safe between
  // submissions: every submission is waited for before the next is recorded. Throws
  // vulkan::VulkanError, naming the sizes, for a table beyond the device's texel-buffer limit
  // (maxTexelBufferElements: 128M texels on lavapipe and desktop GPUs, 65,536 at the least).
  void bind(vulkan::DescriptorSet& d, const GpuMeshTable& meshes);

 private:
  const vulkan::Context* ctx_ = nullptr;
  uint32_t first_ = 0;
  vk::raii::Sampler albedo_sampler_{nullptr};  // bilinear, repeating
  vk::raii::BufferView vertex_view_{nullptr};  // of the bound table's shading vertices
  uint64_t bound_mesh_id_ = 0;                  // GpuMeshTable::id() the bindings point at
};

}  // namespace posefree
