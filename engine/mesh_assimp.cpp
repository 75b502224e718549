// The assimp loader of load_mesh: OBJ, STL and the other formats assimp reads, gathered
// into one Mesh (engine/mesh_loaders.h).
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fmt/format.h>

#include "engine/mesh_loaders.h"
#include "engine/text.h"

namespace posefree::mesh_loaders {
namespace {

namespace fs = std::filesystem;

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

}  // namespace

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

}  // namespace posefree::mesh_loaders
