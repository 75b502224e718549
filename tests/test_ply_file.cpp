// posefree's own PLY reader (engine/ply_file.h): the three encodings read the same values,
// attributes land where the names say, polygons are split inside their outline, and every
// malformed row is an error naming where it is.
#include "engine/ply_file.h"

#include <gtest/gtest.h>

#include <bit>
#include <cstring>
#include <fstream>
#include <string>

#include "engine/mesh.h"
#include "tests/scratch_dir.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

class PlyFile : public ::testing::Test {
 protected:
  fs::path write(const std::string& name, const std::string& contents) const {
    const fs::path path = dir_ / name;
    std::ofstream(path, std::ios::binary) << contents;
    return path;
  }
  // The MeshError read_ply throws for `contents`, or "no MeshError".
  std::string error_of(const std::string& contents) const {
    const fs::path path = write("bad.ply", contents);
    try {
      read_ply(path);
    } catch (const MeshError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path.string()), std::string::npos) << what;
      return what;
    }
    return "no MeshError";
  }

  testing::ScratchDir scratch_{"posefree_test_ply_file"};
  const fs::path dir_ = scratch_.path();
};

// One header for every encoding: a triangle with normals, uchar colours and texcoords, an edge
// element between, and a face element with a per-face list that is not the vertex indices.
std::string header(const std::string& format) {
  return "ply\nformat " + format + " 1.0\ncomment TextureFile skin.png\nelement vertex 3\n"
         "property float x\nproperty float y\nproperty double z\nproperty float nx\n"
         "property float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n"
         "property uchar blue\nproperty uchar alpha\nproperty float texture_u\n"
         "property float texture_v\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
         "element face 1\nproperty list uchar uint vertex_indices\nproperty list uchar float texcoord\n"
         "end_header\n";
}

struct Row {
  float x, y;
  double z;
  float nx, ny, nz;
  uint8_t rgba[4];
  float u, v;
};
const Row kRows[3] = {{0, 0, 0.5, 0, 0, 1, {255, 0, 0, 255}, 0, 0},
                      {10, 0, 0.5, 0, 0, 1, {0, 128, 0, 255}, 1, 0},
                      {0, 20, 0.5, 0, 0, 1, {0, 0, 51, 255}, 0, 0.25f}};

template <typename T>
void put(std::string& out, T value, bool big_endian) {
  char raw[sizeof(T)];
  std::memcpy(raw, &value, sizeof(T));
  if (big_endian == (std::endian::native == std::endian::little)) std::reverse(raw, raw + sizeof(T));
  out.append(raw, sizeof(T));
}

std::string binary(bool big_endian) {
  std::string s = header(big_endian ? "binary_big_endian" : "binary_little_endian");
  for (const Row& r : kRows) {
    put(s, r.x, big_endian), put(s, r.y, big_endian), put(s, r.z, big_endian);
    put(s, r.nx, big_endian), put(s, r.ny, big_endian), put(s, r.nz, big_endian);
    for (uint8_t c : r.rgba) put(s, c, big_endian);
    put(s, r.u, big_endian), put(s, r.v, big_endian);
  }
  put(s, int32_t(0), big_endian), put(s, int32_t(1), big_endian);  // the edge
  put(s, uint8_t(3), big_endian);
  for (uint32_t i : {0u, 1u, 2u}) put(s, i, big_endian);
  put(s, uint8_t(2), big_endian), put(s, 0.5f, big_endian), put(s, 0.5f, big_endian);
  return s;
}

const std::string kAscii = header("ascii") +
                           "0 0 0.5 0 0 1 255 0 0 255 0 0\n"
                           "+10 0 0.5 0 0 1 0 128 0 255 1 0\n"  // a plus sign, as some writers put it
                           "0 20 0.5 0 0 1 0 0 51 255 0 0.25\n"
                           "0 1\n"
                           "3 0 1 2 2 0.5 0.5\n";

TEST_F(PlyFile, EveryEncodingReadsTheSameValues) {
  for (const auto& [name, contents] : {std::pair{"ascii.ply", kAscii},
                                       std::pair{"le.ply", binary(false)},
                                       std::pair{"be.ply", binary(true)}}) {
    SCOPED_TRACE(name);
    const PlyContents ply = read_ply(write(name, contents));
    ASSERT_EQ(ply.positions.size(), 3u);
    EXPECT_EQ(ply.positions[1], glm::vec3(10, 0, 0.5f));
    EXPECT_EQ(ply.positions[2], glm::vec3(0, 20, 0.5f));
    ASSERT_EQ(ply.normals.size(), 3u);
    EXPECT_EQ(ply.normals[0], glm::vec3(0, 0, 1));
    ASSERT_EQ(ply.colors.size(), 3u);  // uchar colours over 255
    EXPECT_EQ(ply.colors[0], glm::vec3(1, 0, 0));
    EXPECT_FLOAT_EQ(ply.colors[1].g, 128.0f / 255.0f);
    EXPECT_FLOAT_EQ(ply.colors[2].b, 0.2f);
    ASSERT_EQ(ply.texcoords.size(), 3u);  // as in the file: v up
    EXPECT_EQ(ply.texcoords[2], glm::vec2(0, 0.25f));
    EXPECT_EQ(ply.triangles, (std::vector<uint32_t>{0, 1, 2}));
    EXPECT_EQ(ply.texture_file, "skin.png");
  }
}

TEST_F(PlyFile, LoadMeshFlipsTexcoordsToImageRows) {
  // No skin.png beside it: the mesh still loads (a warning), with its texcoords.
  const Mesh mesh = load_mesh(write("tex.ply", kAscii));
  ASSERT_EQ(mesh.texcoords.size(), 3u);
  EXPECT_EQ(mesh.texcoords[2], glm::vec2(0, 0.75f));
  EXPECT_EQ(mesh.colors[0], glm::vec3(1, 0, 0));
  EXPECT_EQ(mesh.triangle_count(), 1u);
}

TEST_F(PlyFile, PolygonsAreSplitInsideTheirOutline) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
      "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n";
  // A dart: corner 1 (2, 1) is reflex, so the diagonal 0-2 runs outside and 1-3 is taken.
  const std::string vertices = "0 0 0\n2 1 0\n4 0 0\n2 4 0\n1 3 0\n";
  const PlyContents ply = read_ply(write(
      "polygons.ply", head + vertices + "4 0 1 2 3\n4 1 2 3 0\n5 0 2 3 4 1\n2 0 1\n"));
  EXPECT_EQ(ply.triangles, (std::vector<uint32_t>{
                               1, 2, 3, 1, 3, 0,        // the dart from its reflex corner 1
                               1, 2, 3, 1, 3, 0,        // the same dart listed from corner 1
                               0, 2, 3, 0, 3, 4, 0, 4, 1  // a pentagon as a fan; the line dropped
                           }));
}

TEST_F(PlyFile, MalformedRowsNameWhereTheyAre) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string vertices = "0 0 0\n1 0 0\n0 1 0\n";
  // Found by fuzzing: a face row starting with ',' made assimp 5.2 abort the process
  // (tests/fuzz/regressions/fuzz_mesh_ply/crash-59f8...).
  std::string e = error_of(head + vertices + "3 0 1 2\n, 0 1 2\n");
  EXPECT_NE(e.find("line 14 (face 1, property 'vertex_indices'): expected an integer, got ','"),
            std::string::npos) << e;
  e = error_of(head + vertices + "3 0 1 2\n3 0 1 7\n");
  EXPECT_NE(e.find("vertex index 7 is not one of the 3 vertices"), std::string::npos) << e;
  e = error_of(head + vertices + "3 0 1 2\n300 0 1 2\n");
  EXPECT_NE(e.find("300 is out of range"), std::string::npos) << e;
  e = error_of(head + "0 0 zero\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n");
  EXPECT_NE(e.find("line 10 (vertex 0, property 'z'): expected a number, got 'zero'"),
            std::string::npos) << e;
  e = error_of(head + vertices + "3 0 1 2\n3 0 1\n");
  EXPECT_NE(e.find("the file ends inside this row"), std::string::npos) << e;

  // Binary: the byte offset, and a list count beyond the file.
  std::string bin = binary(false);
  e = error_of(bin.substr(0, bin.size() - 3));
  EXPECT_NE(e.find("(face 0, property 'texcoord'): the file ends inside this row"),
            std::string::npos) << e;
  bin[bin.size() - 22] = char(200);  // the face's index count
  e = error_of(bin);
  EXPECT_NE(e.find("a list of 200 entries does not fit in the 21 bytes left"), std::string::npos) << e;

  e = error_of("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n1\n2\n");
  EXPECT_NE(e.find("no x, y and z"), std::string::npos) << e;
  e = error_of("ply\nformat ascii 1.0\nelement vertex 1000000000\nend_header\n");
  EXPECT_NE(e.find("PLY header line 3: element 'vertex' has 1000000000 rows but no properties"),
            std::string::npos) << e;
  e = error_of("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
               "end_header\n3 0 1 2\n");
  EXPECT_NE(e.find("no 'element vertex'"), std::string::npos) << e;
}

}  // namespace
}  // namespace posefree
