// PLY meshes (paulbourke.net/dataformats/ply), read by posefree itself: ASCII and both binary
// byte orders. BOP's models are PLY, and Debian's assimp 5.2 hung, leaked and aborted on
// malformed PLY files that fuzzing found (docs/reliability.md), so this reader validates every
// header line and every row and reports the first problem as a MeshError naming the file and the
// header line, body line (ASCII) or byte offset (binary), element row and property.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace posefree {

// What a PLY file's `vertex` and `face` elements hold; other elements are read and skipped.
// Attribute arrays are empty when the file lacks them, or one per vertex.
struct PlyContents {
  std::vector<glm::vec3> positions;   // x, y, z
  std::vector<glm::vec3> normals;     // nx, ny, nz
  std::vector<glm::vec3> colors;      // red, green, blue; integer types divided by their maximum
  std::vector<glm::vec2> texcoords;   // texture_u/v, u/v or s/t, as in the file (v up)
  std::vector<uint32_t> triangles;    // 3 per triangle (polygons split, points and lines dropped)
  std::string texture_file;           // "comment TextureFile NAME", relative to the file
};

// Reads a PLY file whole. Throws MeshError.
PlyContents read_ply(const std::filesystem::path& path);

}  // namespace posefree
