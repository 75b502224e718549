// A mesh in device memory: one buffer per vertex attribute, an index buffer and its texture
// (a 1x1 white one for untextured meshes, so one shader serves both).
#pragma once

#include "engine/mesh.h"
#include "engine/vk/resources.h"

namespace posefree {

class GpuMesh {
 public:
  GpuMesh(vulkan::Context& ctx, const Mesh& mesh);

  const std::string& name() const { return name_; }
  uint32_t index_count() const { return index_count_; }
  size_t vertex_count() const { return vertex_count_; }
  size_t triangle_count() const { return index_count_ / 3; }
  const vulkan::Buffer& positions() const { return positions_; }
  const vulkan::Buffer& normals() const { return normals_; }
  const vulkan::Buffer& colors() const { return colors_; }
  const vulkan::Buffer& texcoords() const { return texcoords_; }
  const vulkan::Buffer& indices() const { return indices_; }
  const vulkan::Image& texture() const { return texture_; }
  bool textured() const { return textured_; }
  vk::DeviceSize memory_bytes() const;
  // Unique for the process lifetime: renderers remember which mesh their descriptors point at by
  // this, not by address, since a new mesh can be allocated where a destroyed one was.
  uint64_t id() const { return id_; }

 private:
  std::string name_;
  uint64_t id_ = 0;
  uint32_t index_count_ = 0;
  size_t vertex_count_ = 0;
  bool textured_ = false;
  vulkan::Buffer positions_, normals_, colors_, texcoords_, indices_;
  vulkan::Image texture_;
};

// Uploads an RGBA8 texture (sampled, left in SHADER_READ_ONLY_OPTIMAL layout).
vulkan::Image upload_texture(vulkan::Context& ctx, const Texture& texture, const std::string& what);

}  // namespace posefree
