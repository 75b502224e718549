// The mesh loaders behind load_mesh (internal to engine/mesh*.cpp): one per file format, and
// what they share to gather parts into one Mesh and to finish it (engine/mesh.cpp).
#pragma once

#include <filesystem>
#include <string>

#include <glm/glm.hpp>

#include "engine/mesh.h"

namespace posefree::mesh_loaders {

// The colour of a vertex whose file gives none.
inline const glm::vec3 kWhite{1.0f};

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
bool claim_texture(Gathered& g, const std::string& source, const std::filesystem::path& path);

// Scales, checks and completes a gathered mesh; errors name the file.
Mesh finish_mesh(Gathered g, const std::filesystem::path& path, float scale);

// Loads the texture a mesh file names (an OBJ material, a PLY TextureFile comment), relative to
// the model file. A missing image
// is not fatal: the mesh is still usable with vertex colours.
void load_texture_file(const std::filesystem::path& model_path, const std::string& name, Texture& out);

// OBJ, STL and the other formats assimp reads (engine/mesh_assimp.cpp).
Mesh load_with_assimp(const std::filesystem::path& path, float scale);

// glTF and GLB (engine/mesh_gltf.cpp).
Mesh load_with_tinygltf(const std::filesystem::path& path, float scale);

}  // namespace posefree::mesh_loaders
