// Helpers for the GPU tests: render a batch and copy its images out, compare with the CPU
// reference, and make pose sets.
#pragma once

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

}  // namespace posefree::testing
