// The tinygltf loader of load_mesh: glTF and GLB scenes (node transforms, triangle primitives,
// the base colour texture) gathered into one Mesh (engine/mesh_loaders.h).
#include <algorithm>
#include <cstring>
#include <functional>
#include <limits>

#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <spdlog/spdlog.h>
#include <tiny_gltf.h>

#include "engine/mesh_loaders.h"
#include "engine/text.h"

namespace posefree::mesh_loaders {
namespace {

namespace fs = std::filesystem;

// One accessor's elements, widened to double (exact for 32-bit indices); normalised integer
// components are mapped to [0, 1] or [-1, 1] as the glTF specification defines.
struct AccessorData {
  int components = 0;
  std::vector<double> values;  // count * components
  size_t count() const { return components ? values.size() / components : 0; }
};

double read_component(const unsigned char* p, int type, bool normalized) {
  auto read = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return v;
  };
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return read(float{});
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? read(uint8_t{}) / 255.0 : read(uint8_t{});
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return normalized ? read(uint16_t{}) / 65535.0 : read(uint16_t{});
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: return read(uint32_t{});
    case TINYGLTF_COMPONENT_TYPE_BYTE:
      return normalized ? std::max(read(int8_t{}) / 127.0, -1.0) : read(int8_t{});
    case TINYGLTF_COMPONENT_TYPE_SHORT:
      return normalized ? std::max(read(int16_t{}) / 32767.0, -1.0) : read(int16_t{});
    default: return std::numeric_limits<double>::quiet_NaN();
  }
}

AccessorData read_accessor(const tinygltf::Model& model, int index, const fs::path& path) {
  auto fail = [&](const std::string& problem) {
    return MeshError(fmt::format("glTF file {}: accessor {} {}", path.string(), index, problem));
  };
  if (index < 0 || size_t(index) >= model.accessors.size()) throw fail("does not exist");
  const tinygltf::Accessor& acc = model.accessors[index];
  if (acc.sparse.isSparse) throw fail("is sparse, which is not supported");
  if (acc.bufferView < 0 || size_t(acc.bufferView) >= model.bufferViews.size())
    throw fail("has no buffer view");
  const tinygltf::BufferView& view = model.bufferViews[acc.bufferView];
  if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size())
    throw fail("refers to a missing buffer");
  const std::vector<unsigned char>& bytes = model.buffers[view.buffer].data;

  AccessorData out;
  out.components = tinygltf::GetNumComponentsInType(acc.type);
  const int component_size = tinygltf::GetComponentSizeInBytes(acc.componentType);
  const int stride = acc.ByteStride(view);
  if (out.components <= 0 || component_size <= 0 || stride <= 0)
    throw fail("has an unsupported type or stride");
  const size_t start = view.byteOffset + acc.byteOffset;
  const size_t end = acc.count == 0 ? start
                                    : start + size_t(stride) * (acc.count - 1) +
                                          size_t(component_size) * out.components;
  if (end > view.byteOffset + view.byteLength || end > bytes.size())
    throw fail("reads past the end of its buffer");

  out.values.reserve(acc.count * out.components);
  for (size_t e = 0; e < acc.count; ++e)
    for (int k = 0; k < out.components; ++k)
      out.values.push_back(read_component(&bytes[start + e * stride + k * component_size],
                                          acc.componentType, acc.normalized));
  return out;
}

glm::dmat4 local_transform(const tinygltf::Node& node) {
  if (node.matrix.size() == 16) return glm::make_mat4(node.matrix.data());
  glm::dmat4 m(1.0);
  if (node.translation.size() == 3)
    m = glm::translate(m,
                       glm::dvec3(node.translation[0], node.translation[1], node.translation[2]));
  if (node.rotation.size() == 4) {
    glm::dquat q;  // glTF stores x, y, z, w; set the members so GLM's constructor order is moot
    q.x = node.rotation[0];
    q.y = node.rotation[1];
    q.z = node.rotation[2];
    q.w = node.rotation[3];
    m *= glm::mat4_cast(q);
  }
  if (node.scale.size() == 3)
    m = glm::scale(m, glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
  return m;
}

// Converts a decoded glTF image (1-4 channels, 8 or 16 bits) to RGBA8; false if unusable.
bool to_rgba8(const tinygltf::Image& image, Texture& out) {
  const int channels = image.component, bytes_per = image.bits / 8;
  const size_t pixels = size_t(std::max(image.width, 0)) * std::max(image.height, 0);
  if (channels < 1 || channels > 4 || (bytes_per != 1 && bytes_per != 2) || pixels == 0 ||
      image.image.size() != pixels * channels * bytes_per)
    return false;
  out.width = image.width;
  out.height = image.height;
  out.rgba.resize(pixels * 4);
  // Little-endian 16-bit samples: the high byte is the second one.
  auto sample = [&](size_t px, int c) {
    return image.image[(px * channels + c) * bytes_per + bytes_per - 1];
  };
  for (size_t px = 0; px < pixels; ++px) {
    uint8_t* dst = &out.rgba[px * 4];
    if (channels <= 2) {  // gray or gray + alpha
      dst[0] = dst[1] = dst[2] = sample(px, 0);
      dst[3] = channels == 2 ? sample(px, 1) : 255;
    } else {
      for (int c = 0; c < 3; ++c) dst[c] = sample(px, c);
      dst[3] = channels == 4 ? sample(px, 3) : 255;
    }
  }
  return true;
}

void take_base_color_texture(const tinygltf::Model& model, int material, const fs::path& path,
                             Gathered& g) {
  if (material < 0 || size_t(material) >= model.materials.size()) return;
  const int tex = model.materials[material].pbrMetallicRoughness.baseColorTexture.index;
  if (tex < 0 || size_t(tex) >= model.textures.size()) return;
  const int source = model.textures[tex].source;
  if (!claim_texture(g, fmt::format("image {}", source), path)) return;
  if (source < 0 || size_t(source) >= model.images.size() ||
      !to_rgba8(model.images[source], g.mesh.texture))
    spdlog::warn("glTF file {}: base colour texture {} has no usable image", path.string(), tex);
}

void append_primitive(const tinygltf::Model& model, const tinygltf::Primitive& prim,
                      const glm::dmat4& world, const fs::path& path, Gathered& g) {
  if (prim.mode != TINYGLTF_MODE_TRIANGLES) {
    spdlog::warn("glTF file {}: skipping a primitive with mode {} (only TRIANGLES is read)",
                 path.string(), prim.mode);
    return;
  }
  const auto attr = [&](const char* name) {
    const auto it = prim.attributes.find(name);
    return it == prim.attributes.end() ? AccessorData{} : read_accessor(model, it->second, path);
  };
  const AccessorData pos = attr("POSITION"), nrm = attr("NORMAL"), col = attr("COLOR_0"),
                     uv = attr("TEXCOORD_0");
  const size_t n = pos.count();
  if (pos.components != 3)
    throw MeshError(fmt::format("glTF file {}: a primitive has no 3D POSITION", path.string()));
  const auto check = [&](const AccessorData& a, const char* name, int min_c, int max_c) {
    if (a.components && (a.count() != n || a.components < min_c || a.components > max_c))
      throw MeshError(fmt::format("glTF file {}: {} does not match POSITION", path.string(), name));
  };
  check(nrm, "NORMAL", 3, 3);
  check(col, "COLOR_0", 3, 4);
  check(uv, "TEXCOORD_0", 2, 2);

  Mesh& m = g.mesh;
  const size_t base = m.positions.size();
  const glm::dmat3 normal_matrix = glm::inverse(glm::transpose(glm::dmat3(world)));
  g.any_texcoords |= uv.components != 0;
  for (size_t i = 0; i < n; ++i) {
    const double* p = &pos.values[i * 3];
    m.positions.emplace_back(world * glm::dvec4(p[0], p[1], p[2], 1.0));
    m.normals.push_back(nrm.components
                            ? glm::vec3(normal_matrix * glm::make_vec3(&nrm.values[i * 3]))
                            : glm::vec3(0.0f));
    m.colors.push_back(
        col.components
            ? glm::clamp(glm::vec3(glm::make_vec3(&col.values[i * col.components])), 0.0f, 1.0f)
            : kWhite);
    m.texcoords.push_back(uv.components ? glm::vec2(glm::make_vec2(&uv.values[i * 2]))
                                        : glm::vec2(0.0f));
  }

  std::vector<uint32_t> local;
  if (prim.indices >= 0) {
    for (double v : read_accessor(model, prim.indices, path).values) {
      if (!(v >= 0 && v < double(n)))
        throw MeshError(
            fmt::format("glTF file {}: index {} is out of range (the primitive has {} vertices)",
                        path.string(), v, n));
      local.push_back(static_cast<uint32_t>(v));
    }
  } else {
    for (size_t i = 0; i < n; ++i) local.push_back(static_cast<uint32_t>(i));
  }
  // A mirroring transform turns counter-clockwise triangles clockwise; restore the winding.
  const bool mirrored = glm::determinant(glm::dmat3(world)) < 0;
  for (size_t t = 0; t + 2 < local.size(); t += 3) {
    m.indices.push_back(static_cast<uint32_t>(base + local[t]));
    m.indices.push_back(static_cast<uint32_t>(base + local[t + (mirrored ? 2 : 1)]));
    m.indices.push_back(static_cast<uint32_t>(base + local[t + (mirrored ? 1 : 2)]));
  }
  if (uv.components) take_base_color_texture(model, prim.material, path, g);
}

}  // namespace

Mesh load_with_tinygltf(const fs::path& path, float scale) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = lower_extension(path) == ".glb"
                      ? loader.LoadBinaryFromFile(&model, &err, &warn, path.string())
                      : loader.LoadASCIIFromFile(&model, &err, &warn, path.string());
  if (!trimmed(warn).empty()) spdlog::warn("glTF file {}: {}", path.string(), trimmed(warn));
  if (!ok)
    throw MeshError(fmt::format("cannot parse glTF file {}: {}", path.string(), trimmed(err)));

  Gathered g;
  const auto add_mesh = [&](int mesh, const glm::dmat4& world) {
    if (mesh < 0 || size_t(mesh) >= model.meshes.size()) return;
    for (const tinygltf::Primitive& prim : model.meshes[mesh].primitives)
      append_primitive(model, prim, world, path, g);
  };
  // A cyclic hierarchy (malformed) would recurse forever: no path is longer than the node count.
  using Visit = std::function<void(int, const glm::dmat4&, size_t)>;
  const Visit visit = [&](int node, const glm::dmat4& parent, size_t depth) {
    if (node < 0 || size_t(node) >= model.nodes.size()) return;
    if (depth > model.nodes.size())
      throw MeshError(fmt::format("glTF file {}: the node hierarchy has a cycle", path.string()));
    const glm::dmat4 world = parent * local_transform(model.nodes[node]);
    add_mesh(model.nodes[node].mesh, world);
    for (int child : model.nodes[node].children) visit(child, world, depth + 1);
  };
  if (model.scenes.empty()) {
    // A file without scenes is a plain mesh library: take every mesh untransformed.
    for (size_t i = 0; i < model.meshes.size(); ++i) add_mesh(static_cast<int>(i), glm::dmat4(1.0));
  } else {
    const size_t scene = model.defaultScene >= 0 && size_t(model.defaultScene) < model.scenes.size()
                             ? size_t(model.defaultScene)
                             : 0;
    for (int node : model.scenes[scene].nodes) visit(node, glm::dmat4(1.0), 0);
  }
  return finish_mesh(std::move(g), path, scale);
}

}  // namespace posefree::mesh_loaders
