// GPU reductions equal CPU counts over the GPU's own masks, exactly.
#include <gtest/gtest.h>

#include <random>

#include "engine/mask_reducer.h"
#include "engine/target_masks.h"
#include "tests/gpu_test_util.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

class MaskReducerTest : public testing::VulkanTest {
 protected:
  // Renders `hyps`, reduces against `targets`, exports the masks; checks every statistic against
  // compute_mask_stats on the exported mask and the host copy of the target.
  // `host_ignore`: the targets' ignore regions as uploaded (empty: none).
  void check(const std::vector<Hypothesis>& hyps, int width, int height,
             const std::vector<std::vector<uint8_t>>& host_targets, TargetMasks* targets,
             const std::vector<std::vector<uint8_t>>& host_ignore = {}) {
    GpuMeshTable mesh(ctx(), testing::object_mesh());
    BatchRenderer renderer(ctx(), {.width = width, .height = height, .max_batch = int(hyps.size())});
    MaskReducer reducer(ctx(), renderer, targets);
    ImageExporter exporter(ctx(), renderer, {.mask = true});
    ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, mesh, hyps);
      reducer.record(cmd);
      exporter.record(cmd);
    });
    const auto gpu = reducer.results();
    const auto images = exporter.images();
    ASSERT_EQ(gpu.size(), hyps.size());
    for (size_t i = 0; i < hyps.size(); ++i) {
      const int t = hyps[i].target;
      const auto cpu = compute_mask_stats(
          images.mask_of(int(i)), t >= 0 ? std::span<const uint8_t>(host_targets[t]) : std::span<const uint8_t>{},
          width, height,
          t >= 0 && !host_ignore.empty() ? std::span<const uint8_t>(host_ignore[t]) : std::span<const uint8_t>{});
      SCOPED_TRACE("hypothesis " + std::to_string(i));
      EXPECT_EQ(gpu[i].area, cpu.area);
      EXPECT_EQ(gpu[i].target_area, cpu.target_area);
      EXPECT_EQ(gpu[i].intersection, cpu.intersection);
      EXPECT_EQ(gpu[i].union_area, cpu.union_area);
      EXPECT_EQ(gpu[i].bbox, cpu.bbox);
      ASSERT_EQ(gpu[i].centroid.has_value(), cpu.centroid.has_value());
      if (cpu.centroid) {
        EXPECT_DOUBLE_EQ(gpu[i].centroid->x, cpu.centroid->x);
        EXPECT_DOUBLE_EQ(gpu[i].centroid->y, cpu.centroid->y);
      }
      EXPECT_FALSE(std::isnan(gpu[i].iou()));
    }
  }

  // n hypotheses against 5 uploaded targets (one of them empty) and none; with `ignore`, each
  // target has an ignore region (random discs that overlap the targets: the overlap is not
  // ignored).
  void check_uploaded(int n, int width, int height, uint32_t seed, bool ignore = false);
};

void MaskReducerTest::check_uploaded(int n, int width, int height, uint32_t seed, bool ignore) {
  const int target_count = 5;
  const auto host = testing::random_targets(target_count, width, height, seed);
  const auto host_ignore = ignore ? testing::random_targets(target_count, width, height, seed + 100)
                                  : std::vector<std::vector<uint8_t>>{};
  TargetMasks targets(ctx(), width, height, target_count);
  std::vector<uint8_t> all, all_ignore;
  for (const auto& m : host) all.insert(all.end(), m.begin(), m.end());
  for (const auto& m : host_ignore) all_ignore.insert(all_ignore.end(), m.begin(), m.end());
  targets.upload(0, all, all_ignore);
  auto hyps = random_views(testing::object_mesh(), n, width, height, 0.8, seed);
  for (int i = 0; i < n; ++i) hyps[i].target = (i % 6) - 1;  // -1 (none) and each target
  check(hyps, width, height, host, &targets, host_ignore);
}

TEST_F(MaskReducerTest, UploadedTargetsN1) { check_uploaded(1, 64, 64, 1); }
TEST_F(MaskReducerTest, UploadedTargetsN7NonSquare) { check_uploaded(7, 80, 48, 2); }
TEST_F(MaskReducerTest, UploadedTargetsN256) { check_uploaded(256, 128, 128, 3); }
TEST_F(MaskReducerTest, UploadedTargetsN1024) { check_uploaded(1024, 64, 64, 4); }
TEST_F(MaskReducerTest, IgnoreRegionsN64NonSquare) { check_uploaded(64, 80, 48, 8, true); }

// Targets rendered from poses straight into their slots: a hypothesis at its target's pose has
// IoU exactly 1; the host copy of the target for the CPU check is the same render, exported.
TEST_F(MaskReducerTest, TargetsRenderedFromPoses) {
  const int w = 96, h = 72;
  auto target_poses = random_views(testing::object_mesh(), 3, w, h, 0.8, 5);
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  BatchRenderer renderer(ctx(), {.width = w, .height = h, .max_batch = 3});
  ImageExporter exporter(ctx(), renderer, {.mask = true});
  TargetMasks targets(ctx(), w, h, 4);
  // Ignore regions everywhere in slots 1..3 before the store: a stored target has none.
  targets.upload(1, std::vector<uint8_t>(size_t(3) * w * h, 0), std::vector<uint8_t>(size_t(3) * w * h, 1));
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, target_poses);
    targets.record_store(cmd, renderer, 1);  // slots 1..3; slot 0 stays as uploaded below
    exporter.record(cmd);
  });
  std::vector<std::vector<uint8_t>> host(4, std::vector<uint8_t>(size_t(w) * h, 0));
  for (int i = 0; i < 3; ++i) {
    const auto m = exporter.images().mask_of(i);
    host[i + 1].assign(m.begin(), m.end());
  }
  targets.upload(0, host[0]);
  auto hyps = random_views(testing::object_mesh(), 8, w, h, 0.8, 6);
  for (int i = 0; i < 3; ++i) hyps[i] = target_poses[i];
  for (int i = 0; i < 8; ++i) hyps[i].target = i < 3 ? i + 1 : i % 4;
  check(hyps, w, h, host, &targets);

  BatchRenderer r2(ctx(), {.width = w, .height = h, .max_batch = 3});
  MaskReducer reducer(ctx(), r2, &targets);
  for (int i = 0; i < 3; ++i) target_poses[i].target = i + 1;
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    r2.record(cmd, mesh, target_poses);
    reducer.record(cmd);
  });
  for (const MaskStats& s : reducer.results()) {
    EXPECT_GT(s.area, 100u);
    EXPECT_DOUBLE_EQ(s.iou(), 1.0);
  }
}

TEST_F(MaskReducerTest, EmptyMaskHasNoCentroidAndZeroIou) {
  auto hyps = random_views(testing::object_mesh(), 2, 64, 64, 0.8, 7);
  hyps[0].pose.t.z = -500;  // behind the camera
  hyps[1].pose.t.x = 1e5;   // off-screen
  for (auto& h : hyps) h.target = 0;
  const auto host = testing::random_targets(1, 64, 64, 8);
  TargetMasks targets(ctx(), 64, 64, 1);
  targets.upload(0, host[0]);
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  BatchRenderer renderer(ctx(), {.width = 64, .height = 64, .max_batch = 2});
  MaskReducer reducer(ctx(), renderer, &targets);
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, hyps);
    reducer.record(cmd);
  });
  for (const MaskStats& s : reducer.results()) {
    EXPECT_EQ(s.area, 0u);
    EXPECT_EQ(s.intersection, 0u);
    EXPECT_EQ(s.union_area, s.target_area);
    EXPECT_EQ(s.iou(), 0.0);
    EXPECT_FALSE(s.centroid.has_value());
    EXPECT_FALSE(s.bbox.has_value());
  }
}

TEST_F(MaskReducerTest, UnknownTargetIsRejected) {
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  BatchRenderer renderer(ctx(), {.width = 32, .height = 32, .max_batch = 2});
  TargetMasks targets(ctx(), 32, 32, 2);
  MaskReducer reducer(ctx(), renderer, &targets);
  auto hyps = random_views(testing::object_mesh(), 1, 32, 32, 0.8, 9);
  hyps[0].target = 2;
  EXPECT_THROW(ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, hyps);
    reducer.record(cmd);
  }),
               std::invalid_argument);
  EXPECT_THROW(targets.upload(1, std::vector<uint8_t>(2 * 32 * 32)), std::invalid_argument);
  EXPECT_THROW(targets.upload(0, std::vector<uint8_t>(100)), std::invalid_argument);
  MaskReducer without_targets(ctx(), renderer, nullptr);
  hyps[0].target = 0;
  EXPECT_THROW(ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, hyps);
    without_targets.record(cmd);
  }),
               std::invalid_argument);
}

// The 32-bit coordinate sums limit the reductions, not the renderer: a 4K frame renders (VSD's
// depth maps at a BOP test camera need nothing more), but a reducer over it is refused by name.
TEST_F(MaskReducerTest, ResolutionBeyondTheSumsIsRefusedByTheReducerOnly) {
  BatchRenderer renderer(ctx(), {.width = 3840, .height = 2160, .max_batch = 1});
  try {
    MaskReducer reducer(ctx(), renderer, nullptr);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("3840x2160 is too large for the 32-bit mask reductions"),
              std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace posefree
