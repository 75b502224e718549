// The exported batch is one contiguous hypothesis-major array per channel, consistent with the
// reductions and with the conventional read-back path.
#include <gtest/gtest.h>

#include "engine/mask_readback.h"
#include "engine/mask_reducer.h"
#include "tests/gpu_test_util.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {


class ImageExportTest : public testing::VulkanTest {
 protected:
  static const Mesh& ape() { return testing::ape(); }
};

TEST_F(ImageExportTest, BatchIsContiguousAndMatchesReductions) {
  const int w = 72, h = 56, n = 9;
  auto hyps = random_views(ape(), n, w, h, 0.8, 1);
  for (int i = 0; i < n; ++i) {  // one view, farther and farther: a different size per image
    hyps[i] = hyps[0];
    hyps[i].pose.t *= 1.0 + 0.15 * i;
  }
  GpuMesh mesh(ctx(), ape());
  BatchRenderer renderer(ctx(), {.width = w, .height = h, .max_batch = 16});
  MaskReducer reducer(ctx(), renderer, nullptr);
  ImageExporter exporter(ctx(), renderer, {.mask = true, .depth = true, .color = true});
  MaskReadback readback(ctx(), renderer);
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, hyps);
    reducer.record(cmd);
    exporter.record(cmd);
    readback.record(cmd);
  });
  const auto images = exporter.images();
  const auto stats = reducer.results();
  ASSERT_EQ(images.count, n);
  ASSERT_EQ(images.mask.size(), size_t(n) * w * h);
  ASSERT_EQ(images.depth.size(), size_t(n) * w * h);
  ASSERT_EQ(images.color.size(), size_t(n) * w * h * 3);
  for (int i = 0; i < n; ++i) {
    const auto mask = images.mask_of(i);
    // The exported mask is the image of hypothesis i (its area is the reduction's).
    EXPECT_EQ(compute_mask_stats(mask, {}, w, h).area, stats[i].area) << i;
    // The conventional read-back path sees the same mask.
    EXPECT_EQ(readback.mask(i), std::vector<uint8_t>(mask.begin(), mask.end())) << i;
    const auto depth = images.depth_of(i);
    const auto color = images.color_of(i);
    for (size_t p = 0; p < mask.size(); ++p) {
      EXPECT_EQ(mask[p] == 255, depth[p] > 0) << i << " " << p;
      if (mask[p]) {
        EXPECT_GT(int(color[3 * p]) + color[3 * p + 1] + color[3 * p + 2], 0);
      }
    }
  }
  // Sizes decrease with distance: the batch is in hypothesis order.
  for (int i = 1; i < n; ++i) EXPECT_LT(stats[i].area, stats[i - 1].area);
}

// A renderer and an exporter that outlive the meshes they drew must draw each new mesh from its
// own buffers, even when it is allocated where a destroyed one was.
TEST_F(ImageExportTest, NewMeshesAreDrawnFromTheirOwnBuffers) {
  const int w = 64, h = 48;
  const auto hyps = random_views(ape(), 3, w, h, 0.8, 2);
  BatchRenderer renderer(ctx(), {.width = w, .height = h, .max_batch = 4});
  ImageExporter exporter(ctx(), renderer, {.mask = true});
  const Mesh square = testing::camera_facing_square();
  const auto cpu = cpu_rasterize(ape(), hyps, w, h, {.depth = false});
  for (int round = 0; round < 4; ++round) {
    const bool draw_ape = round % 2 == 1;
    GpuMesh mesh(ctx(), draw_ape ? ape() : square);
    ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, mesh, hyps);
      exporter.record(cmd);
    });
    if (!draw_ape) continue;
    for (int i = 0; i < 3; ++i)
      EXPECT_LE(testing::compare_masks(exporter.images().mask_of(i), cpu.mask_of(i)).differing, 2u)
          << round << " " << i;
  }
}

// Colour comes from the texture where the mesh has one: a camera-facing quad whose 2x1 texture is
// red on the left half and green on the right.
TEST_F(ImageExportTest, TexturedMeshShowsItsTexture) {
  Mesh quad = testing::camera_facing_square();
  quad.texcoords = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  quad.texture = Texture{2, 1, {255, 0, 0, 255, 0, 255, 0, 255}};
  Hypothesis h;
  h.pose.t = {0, 0, 500};
  h.K = {200, 200, 63.5, 63.5};
  GpuMesh mesh(ctx(), quad);
  BatchRenderer renderer(ctx(), {.width = 128, .height = 128, .max_batch = 1});
  ImageExporter exporter(ctx(), renderer, {.mask = true, .color = true});
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, std::span(&h, 1));
    exporter.record(cmd);
  });
  const auto color = exporter.images().color_of(0);
  auto pixel = [&](int x, int y) { return &color[3 * (size_t(y) * 128 + x)]; };
  // The quad spans columns 44..83; columns 54 and 73 sit on the two texel centres (u = 1/4, 3/4).
  const uint8_t* left = pixel(54, 64);
  const uint8_t* right = pixel(73, 64);
  EXPECT_GT(left[0], 200);
  EXPECT_LT(left[1], 60);
  EXPECT_GT(right[1], 200);
  EXPECT_LT(right[0], 60);
  EXPECT_EQ(pixel(10, 10)[0] + pixel(10, 10)[1], 0);  // background
}

}  // namespace
}  // namespace posefree
