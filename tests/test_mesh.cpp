#include "engine/mesh.h"

#include <gtest/gtest.h>

#include "tests/lmo_data.h"
#include "tests/scratch_dir.h"

#include <unistd.h>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <string>

#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

namespace posefree {
namespace {

namespace fs = std::filesystem;

const fs::path kModels = testing::lmo_dir() / "models";
const fs::path kApe = kModels / "obj_000001.ply";
const fs::path kToyFigure = fs::path(POSEFREE_ASSETS_DIR) / "toy_figure.ply";

// A scratch directory per test, removed afterwards.
class MeshFiles : public ::testing::Test {
 protected:
  fs::path write(const std::string& name, const std::string& contents) const {
    const fs::path path = dir_ / name;
    std::ofstream(path, std::ios::binary) << contents;
    return path;
  }

  testing::ScratchDir scratch_{"posefree_test_mesh"};
  const fs::path dir_ = scratch_.path();
};

// Asserts that load_mesh(path) throws a MeshError naming the file.
void expect_mesh_error(const fs::path& path) {
  try {
    load_mesh(path);
    ADD_FAILURE() << "no MeshError for " << path;
  } catch (const MeshError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
}

// The unit cube [0, 1]^3 as a closed, consistently wound triangle mesh in memory.
Mesh unit_cube() {
  Mesh m;
  m.name = "cube";
  for (int i = 0; i < 8; ++i) m.positions.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  for (const glm::vec3& p : m.positions) m.normals.push_back(glm::normalize(p - glm::vec3(0.5f)));
  m.colors.assign(8, glm::vec3(1.0f));
  m.indices = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
               2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
  return m;
}

// Normals must be unit and point away from `centre` (true for a convex mesh around it).
void expect_outward_unit_normals(const Mesh& m, glm::vec3 centre) {
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    EXPECT_NEAR(glm::length(m.normals[i]), 1.0f, 1e-4f) << m.name << " vertex " << i;
    EXPECT_GT(glm::dot(m.normals[i], m.positions[i] - centre), 0.0f) << m.name << " vertex " << i;
  }
}

// --- LINEMOD meshes ------------------------------------------------------------------------------

TEST(Mesh, ApeKeepsEveryFileVertex) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const Mesh ape = load_mesh(kApe);
  EXPECT_EQ(ape.name, "obj_000001");
  EXPECT_EQ(ape.vertex_count(), 5841u);
  EXPECT_EQ(ape.triangle_count(), 11678u);
  EXPECT_NO_THROW(validate_mesh(ape));
  ASSERT_EQ(ape.normals.size(), ape.vertex_count());
  for (const glm::vec3& n : ape.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-3f);
  ASSERT_EQ(ape.colors.size(), ape.vertex_count());
  size_t white = 0;
  for (const glm::vec3& c : ape.colors) white += c == glm::vec3(1.0f);
  EXPECT_LT(white, ape.vertex_count() / 2);
  // The first vertex of the file: -23.0565 17.4191 -6.756 ... 148 57 57 255.
  EXPECT_NEAR(ape.positions[0].x, -23.0565f, 1e-4f);
  EXPECT_NEAR(ape.colors[0].r, 148 / 255.0f, 1e-4f);
  EXPECT_FALSE(ape.has_texture());
}

TEST(Mesh, DiametersAndBoundsMatchModelsInfo) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const nlohmann::json info = nlohmann::json::parse(std::ifstream(kModels / "models_info.json"));
  ASSERT_EQ(info.size(), 6u);
  for (const auto& [id, entry] : info.items()) {
    const fs::path path = kModels / ("obj_" + std::string(6 - id.size(), '0') + id + ".ply");
    const Mesh mesh = load_mesh(path);
    const auto start = std::chrono::steady_clock::now();
    const double diameter = mesh_diameter(mesh);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("obj %s: %zu vertices, diameter %.3f mm in %.3f s\n", id.c_str(),
                mesh.vertex_count(), diameter, seconds);
    EXPECT_NEAR(diameter, entry["diameter"].get<double>(), 0.01) << path;
    const Bounds b = mesh_bounds(mesh);
    EXPECT_NEAR(b.min.x, entry["min_x"].get<double>(), 0.01) << path;
    EXPECT_NEAR(b.min.y, entry["min_y"].get<double>(), 0.01) << path;
    EXPECT_NEAR(b.min.z, entry["min_z"].get<double>(), 0.01) << path;
    EXPECT_NEAR(b.max.x - b.min.x, entry["size_x"].get<double>(), 0.01) << path;
    EXPECT_NEAR(b.max.y - b.min.y, entry["size_y"].get<double>(), 0.01) << path;
    EXPECT_NEAR(b.max.z - b.min.z, entry["size_z"].get<double>(), 0.01) << path;
  }
}

TEST(Mesh, ScaleMultipliesPositions) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const Mesh mm = load_mesh(kApe);
  const Mesh m = load_mesh(kApe, 0.001f);
  ASSERT_EQ(m.vertex_count(), mm.vertex_count());
  for (size_t i = 0; i < m.vertex_count(); i += 97)
    EXPECT_NEAR(glm::distance(m.positions[i], mm.positions[i] * 0.001f), 0.0f, 1e-7f);
  EXPECT_NEAR(mesh_diameter(m), mesh_diameter(mm) * 0.001, 1e-6);
  EXPECT_THROW(load_mesh(kApe, 0.0f), MeshError);
}

// --- Diameter ------------------------------------------------------------------------------------

double brute_force_diameter(const Mesh& m) {
  double best = 0;
  for (size_t i = 0; i < m.vertex_count(); ++i)
    for (size_t j = i + 1; j < m.vertex_count(); ++j)
      best = std::max(best, glm::distance(glm::dvec3(m.positions[i]), glm::dvec3(m.positions[j])));
  return best;
}

Mesh point_cloud(size_t n, bool on_sphere, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss;
  Mesh m;
  for (size_t i = 0; i < n; ++i) {
    const glm::vec3 p{gauss(rng), gauss(rng) * 0.5f, gauss(rng) * 2.0f};
    m.positions.push_back(on_sphere ? 50.0f * glm::normalize(p) : 20.0f * p);
  }
  return m;
}

TEST(Mesh, DiameterIsExactOnRandomClouds) {
  for (unsigned seed = 1; seed <= 3; ++seed) {
    for (bool sphere : {false, true}) {
      const Mesh m = point_cloud(1500, sphere, seed);
      EXPECT_DOUBLE_EQ(mesh_diameter(m), brute_force_diameter(m)) << seed << " " << sphere;
    }
  }
  EXPECT_EQ(mesh_diameter(Mesh{}), 0.0);
}

// Points on a sphere defeat the radius pruning: the full quadratic scan must still be quick.
TEST(Mesh, DiameterIsFastWithoutPruning) {
  const Mesh m = point_cloud(25000, true, 7);
  const auto start = std::chrono::steady_clock::now();
  const double d = mesh_diameter(m);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("25000 points on a sphere: diameter %.4f in %.3f s\n", d, seconds);
  EXPECT_NEAR(d, 100.0, 0.1);
  // About 0.2-0.3 s on 2 cores at -O3; unoptimised and sanitizer builds take seconds.
#if defined(__OPTIMIZE__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
  EXPECT_LT(seconds, 1.0);
#endif
}

// --- Other formats -------------------------------------------------------------------------------

TEST_F(MeshFiles, ObjCubeGetsOutwardNormals) {
  const fs::path path =
      write("Cube.OBJ",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n"
            "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n");
  const Mesh cube = load_mesh(path);
  EXPECT_EQ(cube.name, "Cube");
  EXPECT_EQ(cube.vertex_count(), 8u);
  EXPECT_EQ(cube.triangle_count(), 12u);
  EXPECT_FALSE(cube.has_texture());
  EXPECT_NO_THROW(validate_mesh(cube));
  expect_outward_unit_normals(cube, glm::vec3(0.5f));
  for (const glm::vec3& c : cube.colors) EXPECT_EQ(c, glm::vec3(1.0f));
  EXPECT_NEAR(mesh_diameter(cube), std::sqrt(3.0), 1e-6);
}

TEST_F(MeshFiles, ObjWithDiffuseTexture) {
  // A 2x1 binary PPM: red, then green. stb_image reads PNM, so no encoder is needed.
  write("tex.ppm", std::string("P6\n2 1\n255\n") + std::string("\xff\x00\x00\x00\xff\x00", 6));
  write("quad.mtl", "newmtl skin\nKd 1 1 1\nmap_Kd tex.ppm\n");
  const fs::path path = write("quad.obj",
                              "mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3 4/4\n");
  const Mesh quad = load_mesh(path);
  ASSERT_TRUE(quad.has_texture());
  EXPECT_EQ(quad.texture.width, 2);
  EXPECT_EQ(quad.texture.height, 1);
  EXPECT_EQ(quad.texture.rgba, (std::vector<uint8_t>{255, 0, 0, 255, 0, 255, 0, 255}));
  ASSERT_EQ(quad.texcoords.size(), quad.vertex_count());
  EXPECT_EQ(quad.triangle_count(), 2u);
  // OBJ's v points up; Mesh's points down into the image.
  for (size_t i = 0; i < quad.vertex_count(); ++i)
    EXPECT_FLOAT_EQ(quad.texcoords[i].y, 1.0f - quad.positions[i].y);
}

TEST_F(MeshFiles, AsciiStlCube) {
  const Mesh obj = unit_cube();
  std::string stl = "solid cube\n";
  for (size_t t = 0; t < obj.triangle_count(); ++t) {
    stl += "facet normal 0 0 0\nouter loop\n";
    for (int k = 0; k < 3; ++k) {
      const glm::vec3 p = obj.positions[obj.indices[t * 3 + k]];
      stl += "vertex " + std::to_string(p.x) + " " + std::to_string(p.y) + " " +
             std::to_string(p.z) + "\n";
    }
    stl += "endloop\nendfacet\n";
  }
  stl += "endsolid cube\n";
  const Mesh cube = load_mesh(write("cube.stl", stl), 10.0f);
  EXPECT_EQ(cube.triangle_count(), 12u);
  EXPECT_NO_THROW(validate_mesh(cube));
  const Bounds b = mesh_bounds(cube);
  EXPECT_EQ(b.min, glm::vec3(0.0f));
  EXPECT_EQ(b.max, glm::vec3(10.0f));
  expect_outward_unit_normals(cube, glm::vec3(5.0f));
}

// glTF's own writer produces the binary container; the base colour texture is embedded as PNG.
TEST_F(MeshFiles, GlbWithNodeTransformsColoursAndTexture) {
  // A unit quad in z = 0 with per-vertex colours and texcoords, bytes laid out in one buffer.
  const std::vector<float> positions = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const std::vector<float> colors = {1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1, 1, 1, 1, 1};
  const std::vector<float> uvs = {0, 0, 1, 0, 1, 1, 0, 1};
  const std::vector<uint16_t> indices = {0, 1, 2, 0, 2, 3};
  tinygltf::Model model;
  tinygltf::Buffer buffer;
  const auto add_view = [&](const void* data, size_t bytes, int target) {
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buffer.data.size();
    view.byteLength = bytes;
    view.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    buffer.data.insert(buffer.data.end(), p, p + bytes);
    model.bufferViews.push_back(view);
    return static_cast<int>(model.bufferViews.size() - 1);
  };
  const auto add_accessor = [&](int view, int component, int type, size_t count) {
    tinygltf::Accessor acc;
    acc.bufferView = view;
    acc.componentType = component;
    acc.type = type;
    acc.count = count;
    if (type == TINYGLTF_TYPE_VEC3) acc.minValues = {0, 0, 0}, acc.maxValues = {1, 1, 0};
    model.accessors.push_back(acc);
    return static_cast<int>(model.accessors.size() - 1);
  };
  constexpr int kArray = TINYGLTF_TARGET_ARRAY_BUFFER, kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT;
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] =
      add_accessor(add_view(positions.data(), 48, kArray), kFloat, TINYGLTF_TYPE_VEC3, 4);
  prim.attributes["COLOR_0"] =
      add_accessor(add_view(colors.data(), 64, kArray), kFloat, TINYGLTF_TYPE_VEC4, 4);
  prim.attributes["TEXCOORD_0"] =
      add_accessor(add_view(uvs.data(), 32, kArray), kFloat, TINYGLTF_TYPE_VEC2, 4);
  prim.indices = add_accessor(add_view(indices.data(), 12, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                              TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR, 6);
  prim.material = 0;
  model.buffers.push_back(buffer);

  tinygltf::Image image;
  image.width = 2;
  image.height = 2;
  image.component = 4;
  image.bits = 8;
  image.pixel_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
  image.mimeType = "image/png";
  image.image = {10, 20, 30, 255, 40, 50, 60, 255, 70, 80, 90, 255, 100, 110, 120, 255};
  model.images.push_back(image);
  tinygltf::Texture texture;
  texture.source = 0;
  model.textures.push_back(texture);
  tinygltf::Material material;
  material.pbrMetallicRoughness.baseColorTexture.index = 0;
  model.materials.push_back(material);

  tinygltf::Mesh mesh;
  mesh.primitives.push_back(prim);
  model.meshes.push_back(mesh);
  // parent: translate by (10, 0, 0); child: scale by 2 and holds the mesh.
  tinygltf::Node parent, child;
  parent.translation = {10, 0, 0};
  parent.children = {1};
  child.scale = {2, 2, 2};
  child.mesh = 0;
  model.nodes = {parent, child};
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  model.asset.version = "2.0";

  const fs::path path = dir_ / "quad.glb";
  ASSERT_TRUE(
      tinygltf::TinyGLTF().WriteGltfSceneToFile(&model, path.string(), true, true, false, true));
  const Mesh quad = load_mesh(path);
  ASSERT_EQ(quad.vertex_count(), 4u);
  EXPECT_EQ(quad.triangle_count(), 2u);
  EXPECT_NO_THROW(validate_mesh(quad));
  EXPECT_EQ(quad.positions[2], glm::vec3(12, 2, 0));
  EXPECT_EQ(quad.colors[1], glm::vec3(0, 1, 0));
  EXPECT_EQ(quad.texcoords[3], glm::vec2(0, 1));
  for (const glm::vec3& n : quad.normals) EXPECT_EQ(n, glm::vec3(0, 0, 1));  // computed, CCW
  ASSERT_TRUE(quad.has_texture());
  EXPECT_EQ(quad.texture.width, 2);
  EXPECT_EQ(quad.texture.rgba, image.image);
}

std::string base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const size_t n = std::min<size_t>(3, bytes.size() - i);  // n bytes give n + 1 characters
    uint32_t v = 0;
    for (size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? uint8_t(bytes[i + k]) : 0u);
    for (size_t k = 0; k < 4; ++k) out += k <= n ? kAlphabet[(v >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

// A hand-written glTF: one triangle, positions only, a node matrix that mirrors x, and an index
// buffer of bytes. `index2` lets a test point the last index past the vertices.
std::string triangle_gltf(uint8_t index2) {
  const float positions[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::string bytes(reinterpret_cast<const char*>(positions), sizeof positions);
  bytes += std::string{0, 1, char(index2)};
  return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "matrix": [-1,0,0,0, 0,1,0,0, 0,0,1,0, 5,0,0,1]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"byteLength": 39, "uri": "data:application/octet-stream;base64,)" +
         base64(bytes) + R"("}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                  {"buffer": 0, "byteOffset": 36, "byteLength": 3}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                 "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5121, "count": 3, "type": "SCALAR"}]})";
}

TEST_F(MeshFiles, HandWrittenGltfWithMirroringNode) {
  const Mesh tri = load_mesh(write("tri.gltf", triangle_gltf(2)));
  ASSERT_EQ(tri.vertex_count(), 3u);
  EXPECT_EQ(tri.positions[1], glm::vec3(4, 0, 0));
  EXPECT_TRUE(tri.texcoords.empty());
  // The mirror flips the winding back, so the face still faces +z.
  EXPECT_EQ(tri.normals[0], glm::vec3(0, 0, 1));
}

TEST_F(MeshFiles, GltfIndexOutOfRangeIsAnError) {
  expect_mesh_error(write("bad_index.gltf", triangle_gltf(7)));
}

// --- The shipped default asset -------------------------------------------------------------------

TEST(Mesh, ToyFigureIsClosedAndShippable) {
  const Mesh toy = load_mesh(kToyFigure);
  EXPECT_NO_THROW(validate_mesh(toy));
  EXPECT_GE(toy.triangle_count(), 8000u);
  EXPECT_LE(toy.triangle_count(), 12000u);
  EXPECT_LT(fs::file_size(kToyFigure), 1u << 20);
  const double diameter = mesh_diameter(toy);
  EXPECT_GT(diameter, 90.0);
  EXPECT_LT(diameter, 110.0);

  std::map<std::pair<uint32_t, uint32_t>, int> edge_uses;
  for (size_t t = 0; t < toy.triangle_count(); ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = toy.indices[t * 3 + k], b = toy.indices[t * 3 + (k + 1) % 3];
      ++edge_uses[{std::min(a, b), std::max(a, b)}];
    }
  for (const auto& [edge, uses] : edge_uses)
    ASSERT_EQ(uses, 2) << "edge " << edge.first << "-" << edge.second;

  glm::vec3 lo(1.0f), hi(0.0f);
  for (const glm::vec3& c : toy.colors) lo = glm::min(lo, c), hi = glm::max(hi, c);
  EXPECT_GT(hi.r - lo.r, 0.3f);  // colours vary across the surface
}

// --- Errors --------------------------------------------------------------------------------------

TEST_F(MeshFiles, MissingFileNamesThePath) {
  const fs::path path = dir_ / "no_such_mesh.ply";
  try {
    load_mesh(path);
    FAIL() << "no MeshError";
  } catch (const MeshError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos) << e.what();
  }
}

TEST_F(MeshFiles, MalformedPlyIsAnError) {
  expect_mesh_error(write("garbage.ply", "this is not a mesh\n\x01\x02\x03"));
  expect_mesh_error(write("empty.ply", ""));

  // Half of a binary file: the header promises more vertices and faces than follow.
  std::ifstream toy(kToyFigure, std::ios::binary);
  const std::string whole((std::istreambuf_iterator<char>(toy)), std::istreambuf_iterator<char>());
  ASSERT_GT(whole.size(), 1000u);
  expect_mesh_error(write("truncated.ply", whole.substr(0, whole.size() / 2)));
}

TEST_F(MeshFiles, PlyProblemsAreErrors) {
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  expect_mesh_error(write("bad_index.ply", header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n"));
  const std::string cloud =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  expect_mesh_error(write("cloud.ply", cloud));
}

// The PLY header is checked line by line (assimp 5.2, which read PLY before engine/ply_file.h,
// hung on one found by fuzzing: tests/fuzz/regressions/fuzz_mesh_ply). The message names the
// line and what was expected.
TEST_F(MeshFiles, MalformedPlyHeaderNamesTheLine) {
  const auto message = [&](const std::string& name, const std::string& contents) -> std::string {
    try {
      load_mesh(write(name, contents));
    } catch (const MeshError& e) {
      return e.what();
    }
    return "no MeshError";
  };
  const std::string element_garbage = message("element.ply", "ply\nformat ascii 1.0\nelement : value is\nend_header\n");
  EXPECT_NE(element_garbage.find("PLY header line 3"), std::string::npos) << element_garbage;
  EXPECT_NE(element_garbage.find("element NAME COUNT"), std::string::npos) << element_garbage;
  const std::string bad_type =
      message("type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty flo x\nend_header\n0\n");
  EXPECT_NE(bad_type.find("line 4"), std::string::npos) << bad_type;
  const std::string no_end = message("no_end.ply", "ply\nformat ascii 1.0\nelement vertex 1\n");
  EXPECT_NE(no_end.find("before end_header"), std::string::npos) << no_end;
  // A count the file cannot hold is refused before anything is allocated for it.
  const std::string huge = message("huge.ply",
                                   "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
                                   "property float x\nproperty float y\nproperty float z\nend_header\n"
                                   "0123456789ab");
  EXPECT_NE(huge.find("declares 4000000000 rows"), std::string::npos) << huge;
}

TEST(Mesh, ValidateRejectsBrokenMeshes) {
  EXPECT_NO_THROW(validate_mesh(unit_cube()));

  Mesh nan_vertex = unit_cube();
  nan_vertex.positions[3].y = std::nanf("");
  EXPECT_THROW(validate_mesh(nan_vertex), MeshError);

  Mesh bad_index = unit_cube();
  bad_index.indices[7] = 8;
  try {
    validate_mesh(bad_index);
    FAIL() << "no MeshError";
  } catch (const MeshError& e) {
    EXPECT_NE(std::string(e.what()).find("cube"), std::string::npos) << e.what();
  }

  Mesh no_triangles = unit_cube();
  no_triangles.indices.clear();
  EXPECT_THROW(validate_mesh(no_triangles), MeshError);

  Mesh short_colors = unit_cube();
  short_colors.colors.pop_back();
  EXPECT_THROW(validate_mesh(short_colors), MeshError);

  Mesh long_normal = unit_cube();
  long_normal.normals[0] *= 2.0f;
  EXPECT_THROW(validate_mesh(long_normal), MeshError);
}

}  // namespace
}  // namespace posefree
