// The exported batch is one contiguous hypothesis-major array per channel, consistent with the
// reductions and with the conventional read-back path; its colour is shaded under the headlight
// by default, or under a directional light per range of the batch.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>

#include "engine/mask_readback.h"
#include "engine/mask_reducer.h"
#include "tests/gpu_test_util.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {


class ImageExportTest : public testing::VulkanTest {
 protected:
};

TEST_F(ImageExportTest, BatchIsContiguousAndMatchesReductions) {
  const int w = 72, h = 56, n = 9;
  auto hyps = random_views(testing::object_mesh(), n, w, h, 0.8, 1);
  for (int i = 0; i < n; ++i) {  // one view, farther and farther: a different size per image
    hyps[i] = hyps[0];
    hyps[i].pose.t *= 1.0 + 0.15 * i;
  }
  GpuMeshTable mesh(ctx(), testing::object_mesh());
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
  const auto hyps = random_views(testing::object_mesh(), 3, w, h, 0.8, 2);
  BatchRenderer renderer(ctx(), {.width = w, .height = h, .max_batch = 4});
  ImageExporter exporter(ctx(), renderer, {.mask = true});
  const Mesh square = testing::camera_facing_square();
  const auto cpu = cpu_rasterize(testing::object_mesh(), hyps, w, h, {.depth = false});
  for (int round = 0; round < 4; ++round) {
    const bool draw_ape = round % 2 == 1;
    GpuMeshTable mesh(ctx(), draw_ape ? testing::object_mesh() : square);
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
  GpuMeshTable mesh(ctx(), quad);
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

// The colour of hypothesis i of a batch rendered by render_on_gpu.
std::span<const uint8_t> color_of(const testing::GpuImages& images, int i) {
  const size_t n = size_t(images.width) * images.height * 3;
  return std::span(images.color).subspan(size_t(i) * n, n);
}

// The batch drawn with mesh m alone (the one-mesh table every hypothesis' image is compared with).
testing::GpuImages render_alone(vulkan::Context& ctx, const Mesh& mesh, std::vector<Hypothesis> hyps) {
  for (Hypothesis& h : hyps) h.mesh = 0;
  return testing::render_on_gpu(ctx, mesh, hyps, 128, 128, Rasterizer::kCompute, true);
}

// A textured mesh keeps its texture in a table with untextured meshes: its colour is exactly that
// of its one-mesh render, and the untextured meshes beside it stay untextured.
TEST_F(ImageExportTest, TexturedMeshKeepsItsTextureInAMixedTable) {
  const std::vector<Mesh> meshes{testing::object_mesh(), testing::textured_square(), testing::camera_facing_square()};
  Hypothesis facing;
  facing.pose.t = {0, 0, 500};
  facing.K = {200, 200, 63.5, 63.5};
  const auto views = random_views(testing::object_mesh(), 2, 128, 128, 0.8, 3);
  std::vector<Hypothesis> hyps{views[0], facing, facing, views[1], facing};
  const std::vector<int> mesh_of{0, 1, 2, 0, 1};
  for (size_t i = 0; i < hyps.size(); ++i) hyps[i].mesh = mesh_of[i];
  const auto mixed = testing::render_on_gpu(ctx(), meshes, hyps, 128, 128, Rasterizer::kCompute, true);
  for (size_t m = 0; m < meshes.size(); ++m) {
    const auto alone = render_alone(ctx(), meshes[m], hyps);
    for (size_t i = 0; i < hyps.size(); ++i)
      if (mesh_of[i] == int(m)) {
        const auto a = color_of(mixed, int(i)), b = color_of(alone, int(i));
        EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "hypothesis " << i << " (mesh " << m << ")";
      }
  }
  auto pixel = [&](int i, int x, int y) { return &color_of(mixed, i)[3 * (size_t(y) * 128 + x)]; };
  // The textured square: red left, green right (as TexturedMeshShowsItsTexture); the plain one grey.
  EXPECT_GT(pixel(1, 54, 64)[0], 200);
  EXPECT_LT(pixel(1, 54, 64)[1], 60);
  EXPECT_GT(pixel(4, 73, 64)[1], 200);
  EXPECT_LT(pixel(4, 73, 64)[0], 60);
  const uint8_t* plain = pixel(2, 54, 64);
  EXPECT_GT(plain[0], 200);
  EXPECT_EQ(plain[0], plain[1]);
  EXPECT_EQ(plain[1], plain[2]);
}

// Two textures of different sizes share the table's array at the larger width and height (2x1
// and 1x2 become 2x2 layers): each mesh still shows its own texture, within a grey level of its
// one-mesh render.
TEST_F(ImageExportTest, TexturesOfDifferentSizesKeepTheirOwnLayer) {
  Mesh tall = testing::textured_square();
  tall.name = "tall textured square";
  tall.texture = Texture{1, 2, {0, 0, 255, 255, 255, 255, 0, 255}};  // blue top, yellow bottom
  const std::vector<Mesh> meshes{testing::textured_square(), testing::object_mesh(), tall};
  GpuMeshTable table(ctx(), meshes);
  EXPECT_TRUE(table.textured());
  EXPECT_TRUE(table.textured(0));
  EXPECT_FALSE(table.textured(1));
  EXPECT_EQ(table.texture().layers(), 2u);
  EXPECT_EQ(table.texture().width(), 2u);
  EXPECT_EQ(table.texture().height(), 2u);
  Hypothesis facing;
  facing.pose.t = {0, 0, 500};
  facing.K = {200, 200, 63.5, 63.5};
  std::vector<Hypothesis> hyps{facing, facing};
  hyps[0].mesh = 2;
  hyps[1].mesh = 0;
  const auto mixed = testing::render_on_gpu(ctx(), meshes, hyps, 128, 128, Rasterizer::kCompute, true);
  for (int i = 0; i < 2; ++i) {
    const auto alone = render_alone(ctx(), meshes[hyps[i].mesh], hyps);
    const auto a = color_of(mixed, i), b = color_of(alone, i);
    int worst = 0;
    for (size_t k = 0; k < a.size(); ++k) worst = std::max(worst, std::abs(int(a[k]) - int(b[k])));
    EXPECT_LE(worst, 1) << "hypothesis " << i;
  }
  auto pixel = [&](int i, int x, int y) { return &color_of(mixed, i)[3 * (size_t(y) * 128 + x)]; };
  EXPECT_GT(pixel(0, 64, 54)[2], 200);  // tall: blue in the top half
  EXPECT_LT(pixel(0, 64, 54)[0], 60);
  EXPECT_GT(pixel(0, 64, 73)[0], 200);  // yellow in the bottom half
  EXPECT_LT(pixel(0, 64, 73)[2], 60);
  EXPECT_GT(pixel(1, 54, 64)[0], 200);  // wide: red left
  EXPECT_GT(pixel(1, 73, 64)[1], 200);  // green right
  EXPECT_LT(pixel(1, 73, 64)[0], 60);
}

// ---- lighting ----

// A camera-facing square of white vertices 500 mm away, filling most of a 128x128 raster.
struct FacingSquare {
  Mesh mesh = testing::camera_facing_square();
  Hypothesis h;
  FacingSquare() {
    h.pose.t = {0, 0, 500};
    h.K = {200, 200, 63.5, 63.5};
  }
};

// Colour of `hyps` of a one-mesh table, each range of the batch under its own light.
std::vector<uint8_t> shaded(vulkan::Context& ctx, const Mesh& mesh, const std::vector<Hypothesis>& hyps,
                            const std::vector<std::pair<int, ExportLighting>>& ranges) {
  GpuMeshTable table(ctx, mesh);
  BatchRenderer renderer(ctx, {.width = 128, .height = 128, .max_batch = int(hyps.size())});
  ImageExporter exporter(ctx, renderer, {.mask = true, .color = true});
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, table, hyps);
    for (size_t r = 0, first = 0; r < ranges.size(); first += ranges[r++].first)
      exporter.record_range(cmd, int(first), ranges[r].first, ranges[r].second);
  });
  const auto c = exporter.images().color;
  return {c.begin(), c.end()};
}

// The default light is the headlight every render has had: albedo x (0.35 + 0.65 |n . v|) with
// v towards the camera, exactly as record() without a light gives it.
TEST_F(ImageExportTest, DefaultLightingIsTheHeadlight) {
  const FacingSquare square;
  const auto views = random_views(testing::object_mesh(), 3, 128, 128, 0.8, 4);
  for (const auto& [mesh, hyps] : {std::pair{&square.mesh, std::vector{square.h}}, std::pair{&testing::object_mesh(), views}}) {
    const auto plain = testing::render_on_gpu(ctx(), *mesh, hyps, 128, 128, Rasterizer::kCompute, true);
    EXPECT_EQ(shaded(ctx(), *mesh, hyps, {{int(hyps.size()), ExportLighting{}}}), plain.color);
    EXPECT_EQ(shaded(ctx(), *mesh, hyps, {{int(hyps.size()), {.to_light = {0, 0, 0}, .ambient = 0.35f,
                                                              .diffuse = 0.65f}}}), plain.color);
  }
  // The square's every pixel, in double precision: n = (0, 0, -1) and the surface at Z = 500.
  const auto plain = testing::render_on_gpu(ctx(), square.mesh, {square.h}, 128, 128, Rasterizer::kCompute, true);
  int checked = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      if (!plain.mask[size_t(y) * 128 + x]) continue;
      const glm::dvec3 p((x - 63.5) / 200 * 500, (y - 63.5) / 200 * 500, 500);
      const double expected = 255 * (0.35 + 0.65 * 500 / glm::length(p));
      for (int ch = 0; ch < 3; ++ch)
        EXPECT_NEAR(plain.color[3 * (size_t(y) * 128 + x) + ch], expected, 0.5 + 1e-3) << x << " " << y;
      ++checked;
    }
  EXPECT_GT(checked, 1000);
}

// A directional light lights the side the camera sees by its own direction: full towards the
// light, the ambient term alone side-on or from behind, whichever way the normals point.
TEST_F(ImageExportTest, DirectionalLightShadesTheSeenSide) {
  const FacingSquare square;
  Hypothesis flipped = square.h;  // turned about y: its normals point away from the camera
  flipped.pose.R = glm::dmat3(-1, 0, 0, 0, 1, 0, 0, 0, -1);
  const auto level = [&](const Hypothesis& h, glm::vec3 to_light) {
    const auto c = shaded(ctx(), square.mesh, {h}, {{1, {.to_light = to_light, .ambient = 0.2f, .diffuse = 0.6f}}});
    return std::array<int, 2>{c[3 * (64 * 128 + 64)], c[3 * (50 * 128 + 78) + 1]};  // two pixels
  };
  for (const Hypothesis& h : {square.h, flipped}) {
    EXPECT_EQ(level(h, {0, 0, -1}), (std::array<int, 2>{204, 204}));  // 255 x (0.2 + 0.6)
    EXPECT_EQ(level(h, {1, 0, 0}), (std::array<int, 2>{51, 51}));     // 255 x 0.2
    EXPECT_EQ(level(h, {0, 0, 1}), (std::array<int, 2>{51, 51}));     // from behind the surface
  }
  const float half = std::sqrt(0.5f);  // 45 deg: 255 x (0.2 + 0.6 cos 45)
  EXPECT_EQ(level(square.h, {half, 0, -half}), (std::array<int, 2>{159, 159}));
}

// Ranges of one batch each get their own light, and every image of the batch is exported.
TEST_F(ImageExportTest, EachRangeOfABatchHasItsOwnLight) {
  const FacingSquare square;
  const std::vector<Hypothesis> hyps(3, square.h);
  const ExportLighting dim{.to_light = {0, 0, -1}, .ambient = 0.1f, .diffuse = 0.3f};
  const ExportLighting bright{.to_light = {0, 0, -1}, .ambient = 0.3f, .diffuse = 0.5f};
  const auto c = shaded(ctx(), square.mesh, hyps, {{1, dim}, {2, bright}});
  const size_t centre = 3 * (64 * 128 + 64), image = 3 * 128 * 128;
  EXPECT_EQ(c[centre], 102);              // 255 x 0.4
  EXPECT_EQ(c[image + centre], 204);      // 255 x 0.8
  EXPECT_EQ(c[2 * image + centre], 204);

  GpuMeshTable table(ctx(), square.mesh);
  BatchRenderer renderer(ctx(), {.width = 128, .height = 128, .max_batch = 3});
  ImageExporter exporter(ctx(), renderer, {.mask = true});
  EXPECT_THROW(ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
                 renderer.record(cmd, table, hyps);
                 exporter.record_range(cmd, 2, 2, {});
               }),
               std::out_of_range);
}

}  // namespace
}  // namespace posefree
