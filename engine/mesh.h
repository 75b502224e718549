// Triangle meshes as the renderers consume them: millimetres, one vertex array per attribute.
#pragma once

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace posefree {

// Thrown for a mesh file that is missing, unreadable, malformed or unusable; the message names
// the file and the problem.
struct MeshError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// An RGBA8 texture image (row-major, top row first).
struct Texture {
  int width = 0, height = 0;
  std::vector<uint8_t> rgba;  // width * height * 4
};

struct Mesh {
  std::string name;                // file stem or a given name, for messages and reports
  std::vector<glm::vec3> positions;  // mm, object frame
  std::vector<glm::vec3> normals;    // unit; computed from faces when the file has none
  std::vector<glm::vec3> colors;     // linear [0, 1]; white when the file has none
  std::vector<glm::vec2> texcoords;  // empty, or one per vertex (u right, v down into texture)
  Texture texture;                   // empty unless texcoords are present
  std::vector<uint32_t> indices;     // 3 per triangle

  size_t vertex_count() const { return positions.size(); }
  size_t triangle_count() const { return indices.size() / 3; }
  bool has_texture() const { return !texcoords.empty() && texture.width > 0; }
};

// Loads PLY (BOP models: mm, normals, vertex colours; engine/ply_file.h), OBJ, STL (assimp) and
// glTF/GLB (tinygltf). `scale` multiplies positions (e.g. 1000 for a file in metres). Throws MeshError.
Mesh load_mesh(const std::filesystem::path& path, float scale = 1.0f);

// Checks the invariants above (sizes, finite values, indices in range, at least one triangle);
// throws MeshError naming `mesh.name` and the first violation.
void validate_mesh(const Mesh& mesh);

// Largest distance between any two vertices, as the BOP toolkit defines the object diameter (mm).
double mesh_diameter(const Mesh& mesh);

// Axis-aligned bounds of the vertices (mm).
struct Bounds {
  glm::vec3 min{0}, max{0};
};
Bounds mesh_bounds(const Mesh& mesh);

}  // namespace posefree
