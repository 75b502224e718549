// Helpers for the GPU tests: render a batch and copy its images out, compare with the CPU
// reference, and make pose sets.
#pragma once

#include <random>
#include <vector>

#include "engine/batch_renderer.h"
#include "engine/cpu_raster.h"
#include "engine/image_export.h"
#include "engine/views.h"
#include "tests/vk_test_env.h"

namespace posefree::testing {

struct GpuImages {
  int width = 0, height = 0, count = 0;
  std::vector<uint8_t> mask;
  std::vector<float> depth;
  std::vector<uint8_t> color;
};

// One submission of `hyps`, each drawing its own mesh of a table of `meshes`.
inline GpuImages render_on_gpu(vulkan::Context& ctx, std::span<const Mesh> meshes,
                               const std::vector<Hypothesis>& hyps, int width, int height,
                               Rasterizer rasterizer = Rasterizer::kCompute, bool color = false) {
  GpuMeshTable gpu_mesh(ctx, meshes);
  BatchRenderer renderer(ctx, {.width = width, .height = height, .max_batch = int(hyps.size()),
                               .rasterizer = rasterizer});
  ImageExporter exporter(ctx, renderer, {.mask = true, .depth = true, .color = color});
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, gpu_mesh, hyps);
    exporter.record(cmd);
  });
  const ImageBatchView v = exporter.images();
  return {width, height, v.count, {v.mask.begin(), v.mask.end()}, {v.depth.begin(), v.depth.end()},
          {v.color.begin(), v.color.end()}};
}

inline GpuImages render_on_gpu(vulkan::Context& ctx, const Mesh& mesh,
                               const std::vector<Hypothesis>& hyps, int width, int height,
                               Rasterizer rasterizer = Rasterizer::kCompute, bool color = false) {
  return render_on_gpu(ctx, std::span<const Mesh>(&mesh, 1), hyps, width, height, rasterizer, color);
}

// The camera-facing square (tests/vk_test_env.h) with a 2x1 texture: red on the left half,
// green on the right.
inline Mesh textured_square() {
  Mesh quad = camera_facing_square();
  quad.name = "textured square";
  quad.texcoords = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  quad.texture = Texture{2, 1, {255, 0, 0, 255, 0, 255, 0, 255}};
  return quad;
}

struct MaskAgreement {
  size_t differing = 0;     // pixels set in exactly one of the two masks
  size_t union_pixels = 0;  // pixels set in either
  double fraction() const { return union_pixels ? double(differing) / union_pixels : 0.0; }
};

inline MaskAgreement compare_masks(std::span<const uint8_t> a, std::span<const uint8_t> b) {
  MaskAgreement m;
  for (size_t i = 0; i < a.size(); ++i) {
    const bool x = a[i] != 0, y = b[i] != 0;
    m.differing += x != y;
    m.union_pixels += x || y;
  }
  return m;
}

// Random discs as uploaded targets (as masks from files or a segmenter would be); the second of
// several is empty.
inline std::vector<std::vector<uint8_t>> random_targets(int count, int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::vector<uint8_t>> out;
  for (int t = 0; t < count; ++t) {
    std::vector<uint8_t> m(size_t(width) * height, 0);
    std::uniform_real_distribution<double> u(0, 1);
    const double cx = u(rng) * width, cy = u(rng) * height, r = (0.1 + 0.3 * u(rng)) * width;
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) < r * r) m[size_t(y) * width + x] = 1 + t % 200;
    out.push_back(std::move(m));
  }
  if (count > 1) std::fill(out[1].begin(), out[1].end(), 0);  // an empty target mask
  return out;
}

}  // namespace posefree::testing
