#include "engine/mesh.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
// The stb_image implementation is compiled once, in engine/image_io.cpp.
#include <stb/stb_image.h>

#include "engine/mesh_loaders.h"
#include "engine/parallel_for.h"
#include "engine/ply_file.h"
#include "engine/text.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;
using mesh_loaders::Gathered, mesh_loaders::claim_texture, mesh_loaders::finish_mesh, mesh_loaders::kWhite,
    mesh_loaders::load_texture_file, mesh_loaders::load_with_assimp, mesh_loaders::load_with_tinygltf;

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

}  // namespace

// --- What the loaders share (engine/mesh_loaders.h) ---------------------------------------------

namespace mesh_loaders {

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

}  // namespace mesh_loaders

namespace {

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
