// The exported batch is one contiguous hypothesis-major array per channel, consistent with the
// reductions and with the conventional read-back path.
#include <gtest/gtest.h>

#include "engine/mask_readback.h"
#include "engine/mask_reducer.h"
#include "tests/gpu_test_util.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

using testing::random_views;

class ImageExportTest : public testing::VulkanTest {
 protected:
  static const Mesh& ape() {
    static const Mesh mesh = load_mesh(testing::lmo_model(1));
    return mesh;
  }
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
      if (mask[p]) EXPECT_GT(int(color[3 * p]) + color[3 * p + 1] + color[3 * p + 2], 0);
    }
  }
  // Sizes decrease with distance: the batch is in hypothesis order.
  for (int i = 1; i < n; ++i) EXPECT_LT(stats[i].area, stats[i - 1].area);
}

}  // namespace
}  // namespace posefree
