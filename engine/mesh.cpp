#include "engine/mesh.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fmt/format.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <spdlog/spdlog.h>
// The stb_image implementation is compiled once, in engine/image_io.cpp.
#include <stb/stb_image.h>
#include <tiny_gltf.h>

#include "engine/parallel_for.h"
#include "engine/ply_file.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

const glm::vec3 kWhite{1.0f};

std::string lower_extension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

std::string trimmed(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  return s;
}

// Vertex attributes are gathered part by part (assimp meshes, glTF primitives). A part without
// normals contributes zero normals and one without texcoords contributes (0, 0), so the arrays
// stay parallel; finish_mesh() fills the normals in and drops texcoords nobody had.
//
// Mesh::texture holds one image: the first one a part uses. `texture_source` names it (a file
// name or a glTF image index) so that parts sharing it do not trigger the warning about others.
struct Gathered {
  Mesh mesh;
  bool any_texcoords = false;
  std::string texture_source;
};

// True if the part's texture `source` should be loaded: no texture yet. Warns about a second one.
bool claim_texture(Gathered& g, const std::string& source, const fs::path& path) {
  if (g.texture_source.empty()) {
    g.texture_source = source;
    return true;
  }
  if (source != g.texture_source)
    spdlog::warn("mesh file {}: uses several textures; only {} is kept", path.string(),
                 g.texture_source);
  return false;
}

// --- Invariants ----------------------------------------------------------------------------------

// The first violation of the invariants the normal computation relies on, or "" if none.
std::string geometry_violation(const Mesh& m) {
  if (m.indices.empty()) return "no triangles";
  if (m.indices.size() % 3 != 0)
    return fmt::format("{} indices, not a multiple of 3", m.indices.size());
  for (size_t i = 0; i < m.positions.size(); ++i) {
    const glm::vec3& p = m.positions[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return fmt::format("vertex {} is not finite ({}, {}, {})", i, p.x, p.y, p.z);
  }
  for (size_t i = 0; i < m.indices.size(); ++i)
    if (m.indices[i] >= m.positions.size())
      return fmt::format("triangle {} uses vertex {} but there are only {} vertices", i / 3,
                         m.indices[i], m.positions.size());
  return {};
}

// The first violation of the per-vertex attribute invariants, or "" if none.
std::string attribute_violation(const Mesh& m) {
  const size_t n = m.positions.size();
  if (m.normals.size() != n || m.colors.size() != n)
    return fmt::format("{} vertices but {} normals and {} colours", n, m.normals.size(),
                       m.colors.size());
  if (!m.texcoords.empty() && m.texcoords.size() != n)
    return fmt::format("{} vertices but {} texcoords", n, m.texcoords.size());
  for (size_t i = 0; i < n; ++i) {
    const float len = glm::length(m.normals[i]);
    if (!(std::abs(len - 1.0f) <= 1e-3f))
      return fmt::format("normal {} has length {} (must be unit)", i, len);
    const glm::vec3& c = m.colors[i];
    if (!(c.r >= 0 && c.r <= 1 && c.g >= 0 && c.g <= 1 && c.b >= 0 && c.b <= 1))
      return fmt::format("colour {} ({}, {}, {}) is outside [0, 1]", i, c.r, c.g, c.b);
  }
  for (size_t i = 0; i < m.texcoords.size(); ++i)
    if (!std::isfinite(m.texcoords[i].x) || !std::isfinite(m.texcoords[i].y))
      return fmt::format("texcoord {} is not finite", i);
  const Texture& t = m.texture;
  if (t.width < 0 || t.height < 0 || t.rgba.size() != size_t(t.width) * t.height * 4)
    return fmt::format("texture is {}x{} but holds {} bytes", t.width, t.height, t.rgba.size());
  if (t.width > 0 && m.texcoords.empty()) return "a texture but no texcoords";
  return {};
}

// --- Normals -------------------------------------------------------------------------------------

// Replaces every normal that is not a usable direction (missing parts contribute zeros) by the
// area-weighted average of the adjacent face normals; normalises the rest.
void fill_normals(Mesh& m) {
  std::vector<bool> missing(m.normals.size());
  bool any_missing = false;
  for (size_t i = 0; i < m.normals.size(); ++i) {
    const float len = glm::length(m.normals[i]);
    missing[i] = !(len > 1e-12f && std::isfinite(len));
    if (missing[i])
      any_missing = true;
    else
      m.normals[i] /= len;
  }
  if (!any_missing) return;

  // The unnormalised cross product has twice the triangle area as its length: area weighting.
  std::vector<glm::dvec3> sum(m.positions.size(), glm::dvec3(0.0));
  for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    const uint32_t a = m.indices[t], b = m.indices[t + 1], c = m.indices[t + 2];
    const glm::dvec3 pa = m.positions[a];
    const glm::dvec3 face =
        glm::cross(glm::dvec3(m.positions[b]) - pa, glm::dvec3(m.positions[c]) - pa);
    sum[a] += face;
    sum[b] += face;
    sum[c] += face;
  }
  for (size_t i = 0; i < m.normals.size(); ++i) {
    if (!missing[i]) continue;
    const double len = glm::length(sum[i]);
    // Unreferenced vertices and those only on zero-area triangles have no direction of their own.
    m.normals[i] = len > 0 ? glm::vec3(sum[i] / len) : glm::vec3(0, 0, 1);
  }
}

// Scales, checks and completes a gathered mesh; errors name the file.
Mesh finish_mesh(Gathered g, const fs::path& path, float scale) {
  Mesh& m = g.mesh;
  m.name = path.stem().string();
  if (!g.any_texcoords) m.texcoords.clear();
  for (glm::vec3& p : m.positions) p *= scale;
  if (std::string v = geometry_violation(m); !v.empty())
    throw MeshError(fmt::format("mesh file {}: {}", path.string(), v));
  fill_normals(m);
  if (std::string v = attribute_violation(m); !v.empty())
    throw MeshError(fmt::format("mesh file {}: {}", path.string(), v));
  return std::move(g.mesh);
}

// --- assimp (OBJ, STL, ...) ---------------------------------------------------------------------

// Loads the texture a mesh file names (an OBJ material, a PLY TextureFile comment), relative to
// the model file. A missing image
// is not fatal: the mesh is still usable with vertex colours.
void load_texture_file(const fs::path& model_path, const std::string& name, Texture& out) {
  const fs::path image_path = model_path.parent_path() / fs::path(name);
  int w = 0, h = 0, channels = 0;
  stbi_uc* data = stbi_load(image_path.string().c_str(), &w, &h, &channels, 4);
  if (!data) {
    spdlog::warn("mesh file {}: cannot load texture {}: {}", model_path.string(),
                 image_path.string(), stbi_failure_reason());
    return;
  }
  out.width = w;
  out.height = h;
  out.rgba.assign(data, data + size_t(w) * h * 4);
  stbi_image_free(data);
}

void append_assimp_mesh(const aiScene& scene, const aiMesh& src, const fs::path& path,
                        Gathered& g) {
  Mesh& m = g.mesh;
  const uint32_t base = static_cast<uint32_t>(m.positions.size());
  const bool has_texcoords = src.HasTextureCoords(0);
  g.any_texcoords |= has_texcoords;
  for (unsigned i = 0; i < src.mNumVertices; ++i) {
    const aiVector3D& p = src.mVertices[i];
    m.positions.emplace_back(p.x, p.y, p.z);
    m.normals.push_back(src.HasNormals()
                            ? glm::vec3(src.mNormals[i].x, src.mNormals[i].y, src.mNormals[i].z)
                            : glm::vec3(0.0f));
    if (src.HasVertexColors(0)) {
      // Float colours from some formats may leave [0, 1].
      const aiColor4D& c = src.mColors[0][i];
      m.colors.push_back(glm::clamp(glm::vec3(c.r, c.g, c.b), 0.0f, 1.0f));
    } else {
      m.colors.push_back(kWhite);
    }
    m.texcoords.push_back(has_texcoords
                              ? glm::vec2(src.mTextureCoords[0][i].x, src.mTextureCoords[0][i].y)
                              : glm::vec2(0.0f));
  }
  // Triangulation leaves points and lines as 1- and 2-index faces: a silhouette ignores them.
  for (unsigned f = 0; f < src.mNumFaces; ++f) {
    const aiFace& face = src.mFaces[f];
    if (face.mNumIndices != 3) continue;
    for (unsigned k = 0; k < 3; ++k) m.indices.push_back(base + face.mIndices[k]);
  }

  aiString texture_name;
  if (!has_texcoords || src.mMaterialIndex >= scene.mNumMaterials ||
      scene.mMaterials[src.mMaterialIndex]->GetTexture(aiTextureType_DIFFUSE, 0, &texture_name) !=
          aiReturn_SUCCESS)
    return;
  if (claim_texture(g, texture_name.C_Str(), path))
    load_texture_file(path, texture_name.C_Str(), m.texture);
}

Mesh load_with_assimp(const fs::path& path, float scale) {
  // OBJ and STL come de-indexed from assimp, so weld them. ValidateDataStructure runs first and
  // rejects out-of-range face indices before other steps read through them. FlipUVs gives the
  // v-down convention of Mesh::texcoords.
  const unsigned flags = aiProcess_ValidateDataStructure | aiProcess_Triangulate |
                         aiProcess_PreTransformVertices | aiProcess_FlipUVs |
                         aiProcess_JoinIdenticalVertices;
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path.string(), flags);
  if (!scene)
    throw MeshError(fmt::format("cannot parse mesh file {}: {}", path.string(),
                                trimmed(importer.GetErrorString())));
  Gathered g;
  for (unsigned i = 0; i < scene->mNumMeshes; ++i)
    append_assimp_mesh(*scene, *scene->mMeshes[i], path, g);
  return finish_mesh(std::move(g), path, scale);
}

// --- PLY (engine/ply_file.h) ----------------------------------------------------------------------

Mesh load_ply(const fs::path& path, float scale) {
  PlyContents ply = read_ply(path);
  Gathered g;
  Mesh& m = g.mesh;
  const size_t n = ply.positions.size();
  m.positions = std::move(ply.positions);
  m.normals = ply.normals.empty() ? std::vector<glm::vec3>(n, glm::vec3(0.0f)) : std::move(ply.normals);
  m.colors.resize(n, kWhite);
  for (size_t i = 0; i < ply.colors.size(); ++i) m.colors[i] = glm::clamp(ply.colors[i], 0.0f, 1.0f);
  g.any_texcoords = !ply.texcoords.empty();
  m.texcoords.resize(n, glm::vec2(0.0f));
  // Mesh::texcoords run v down into the image; PLY's v runs up.
  for (size_t i = 0; i < ply.texcoords.size(); ++i)
    m.texcoords[i] = glm::vec2(ply.texcoords[i].x, 1.0f - ply.texcoords[i].y);
  m.indices = std::move(ply.triangles);
  if (g.any_texcoords && !ply.texture_file.empty() && claim_texture(g, ply.texture_file, path))
    load_texture_file(path, ply.texture_file, m.texture);
  return finish_mesh(std::move(g), path, scale);
}

// --- tinygltf (glTF, GLB) ------------------------------------------------------------------------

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

}  // namespace

Mesh load_mesh(const fs::path& path, float scale) {
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw MeshError(fmt::format("mesh file not found: {} (check the --mesh path)", path.string()));
  if (!fs::is_regular_file(path, ec))
    throw MeshError(fmt::format("mesh path is not a regular file: {}", path.string()));
  if (!std::ifstream(path, std::ios::binary))
    throw MeshError(fmt::format("cannot open mesh file {} (check its permissions)", path.string()));
  if (!(scale > 0 && std::isfinite(scale)))
    throw MeshError(fmt::format("mesh file {}: scale must be positive and finite, got {}",
                                path.string(), scale));
  const std::string ext = lower_extension(path);
  if (ext == ".ply") return load_ply(path, scale);
  return ext == ".gltf" || ext == ".glb" ? load_with_tinygltf(path, scale)
                                         : load_with_assimp(path, scale);
}

void validate_mesh(const Mesh& mesh) {
  std::string v = geometry_violation(mesh);
  if (v.empty()) v = attribute_violation(mesh);
  if (!v.empty()) throw MeshError(fmt::format("mesh '{}': {}", mesh.name, v));
}

Bounds mesh_bounds(const Mesh& mesh) {
  if (mesh.positions.empty()) return {};
  Bounds b{mesh.positions[0], mesh.positions[0]};
  for (const glm::vec3& p : mesh.positions) {
    b.min = glm::min(b.min, p);
    b.max = glm::max(b.max, p);
  }
  return b;
}

// Exact, but rarely quadratic: with r_i the distance of vertex i from the bounds centre, no pair
// (i, j) is farther apart than r_i + r_j. A cheap lower bound L (a few farthest-point sweeps,
// usually the answer already) therefore rules out every pair with r_i + r_j < L, and with the
// vertices sorted by r, the pairs left for vertex i are a prefix of those after it.
double mesh_diameter(const Mesh& mesh) {
  const size_t n = mesh.positions.size();
  if (n < 2) return 0.0;
  const Bounds b = mesh_bounds(mesh);
  const glm::dvec3 centre = (glm::dvec3(b.min) + glm::dvec3(b.max)) * 0.5;

  std::vector<std::pair<double, glm::dvec3>> by_radius(n);
  for (size_t i = 0; i < n; ++i) {
    const glm::dvec3 p = mesh.positions[i];
    by_radius[i] = {glm::length(p - centre), p};
  }
  std::sort(by_radius.begin(), by_radius.end(),
            [](const auto& a, const auto& c) { return a.first > c.first; });
  // Structure of arrays, so that the inner loop vectorises.
  std::vector<double> r(n), x(n), y(n), z(n);
  for (size_t i = 0; i < n; ++i) {
    r[i] = by_radius[i].first;
    x[i] = by_radius[i].second.x;
    y[i] = by_radius[i].second.y;
    z[i] = by_radius[i].second.z;
  }

  const auto farthest_from = [&](size_t i) {
    size_t best = i;
    double best_d2 = -1;
    for (size_t j = 0; j < n; ++j) {
      const double dx = x[j] - x[i], dy = y[j] - y[i], dz = z[j] - z[i];
      const double d2 = dx * dx + dy * dy + dz * dz;
      if (d2 > best_d2) best_d2 = d2, best = j;
    }
    return std::pair{best, best_d2};
  };
  double lower_d2 = 0;
  for (size_t i = 0, sweep = 0; sweep < 3; ++sweep) {
    const auto [j, d2] = farthest_from(i);
    lower_d2 = std::max(lower_d2, d2);
    i = j;
  }
  // The margin keeps rounding in r_i + r_j from pruning a pair that ties the bound.
  const double prune_below = std::sqrt(lower_d2) * (1.0 - 1e-9);

  // Pairs (i, j > i) by rows i, 16 rows at a time; each worker keeps its own maximum.
  const int threads = worker_threads(0);
  std::vector<double> worker_best(size_t(threads), lower_d2);
  parallel_for(n - 1, threads, 16, [&](int worker, size_t i) {
    // First index after i whose radius is too small to pair with vertex i.
    const double need = prune_below - r[i];
    const auto too_small =
        std::partition_point(r.begin() + i + 1, r.end(), [need](double rj) { return rj >= need; });
    const size_t end = static_cast<size_t>(too_small - r.begin());
    const double xi = x[i], yi = y[i], zi = z[i];
    double local = 0;
#pragma omp simd reduction(max : local)
    for (size_t j = i + 1; j < end; ++j) {
      const double dx = x[j] - xi, dy = y[j] - yi, dz = z[j] - zi;
      local = std::max(local, dx * dx + dy * dy + dz * dz);
    }
    double& best = worker_best[size_t(worker)];
    best = std::max(best, local);
  });
  const double best_d2 = *std::max_element(worker_best.begin(), worker_best.end());
  return std::sqrt(best_d2);
}

}  // namespace posefree
