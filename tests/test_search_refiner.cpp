// The batched search refiner on real LM-O frames: it raises the IoU and brings poses closer; and,
// on the toy figure, what its scores do with a visible-part mask.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "engine/cpu_raster.h"

#include "engine/mesh_lod.h"
#include "envs/bop_dataset.h"
#include "envs/episode_source.h"
#include "envs/pose_metrics.h"
#include "envs/search_refiner.h"
#include "tests/test_data.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

class SearchRefinerTest : public testing::VulkanTest {};

TEST(SearchCandidates, JointAndSingleSets) {
  EXPECT_EQ(discrete_candidates(true).size(), 168u);   // 13 x 13 minus the no-op pair
  EXPECT_EQ(discrete_candidates(false).size(), 24u);   // 12 rotation ops + 12 translation ops
}

TEST_F(SearchRefinerTest, RaisesIouAndReducesProjectionError) {
  const BopDataset data = testing::open_test_dataset(0.8);
  const auto anns = data.annotations();
  const auto starts = noisy_starts(std::span(anns).first(4), {}, 4);
  const Intrinsics K = data.images().front().K;  // one camera for the whole dataset
  std::vector<SearchEpisode> episodes;
  for (const auto& s : starts) episodes.push_back({.target = {.K = K, .pose = s.annotation->pose}, .initial = s.initial});

  SearchConfig config;
  config.steps = 12;
  config.frame = {.width = 96, .height = 72};
  const Mesh mesh = simplify_mesh(testing::object_mesh(), 2048);
  int calls = 0;
  const auto results = refine_by_search(ctx(), std::span(&mesh, 1), episodes, config, [&](int, int, int) { ++calls; });
  EXPECT_GT(calls, 1);

  const auto model = ModelPoints::of(data.objects().at(1));
  const auto points = model.points();
  double iou0 = 0, iou = 0;
  for (size_t i = 0; i < results.size(); ++i) {
    const SearchResult& r = results[i];
    ASSERT_EQ(r.trajectory.size(), size_t(config.steps + 1));
    EXPECT_GE(r.iou, r.iou_initial) << i;  // greedy: never worse
    iou0 += r.iou_initial / results.size();
    iou += r.iou / results.size();
    EXPECT_LT(proj2d_error(points, r.pose, starts[i].annotation->pose, K),
              proj2d_error(points, starts[i].initial, starts[i].annotation->pose, K)) << i;
  }
  EXPECT_GT(iou, iou0 + 0.2);
  EXPECT_GT(iou, 0.75);
}

// An object whose lower half an occluder hides, started at its true pose, refined against the
// visible half: the IoU search shrinks and lifts the pose into what is seen; the visible score,
// with the occluder as the target's ignore region and the prior refine --detections uses, keeps
// the true pose (it explains the mask fully). No centring term in either (a visible part's
// centroid is not the object's).
TEST_F(SearchRefinerTest, VisibleScoreKeepsAnOccludedObjectWhereItIs) {
  const Mesh mesh = load_mesh(std::string(POSEFREE_ASSETS_DIR) + "/toy_figure.ply");
  const int w = 320, h = 240;
  const Intrinsics K{500, 500, 160, 120};
  const Bounds b = mesh_bounds(mesh);
  const double extent = std::max({b.max.x - b.min.x, b.max.y - b.min.y, b.max.z - b.min.z});
  const Pose truth{glm::dmat3(1.0), glm::dvec3(0, 0, extent * 500 / 100)};  // about 100 px tall
  const CpuRasterOutput full = cpu_rasterize(mesh, std::vector<Hypothesis>{{.pose = truth, .K = K}}, w, h);
  const MaskStats whole = compute_mask_stats(full.mask_of(0), {}, w, h);
  ASSERT_TRUE(whole.bbox);
  const int cut = whole.bbox->y + whole.bbox->height / 2;
  std::vector<uint8_t> visible(full.mask_of(0).begin(), full.mask_of(0).end()), occluder(size_t(w) * h, 0);
  for (int y = cut; y < h; ++y)
    for (int x = 0; x < w; ++x) visible[size_t(y) * w + x] = 0, occluder[size_t(y) * w + x] = 255;

  const auto refine = [&](SearchScore score, bool with_ignore, StartPrior prior = {}) {
    SearchEpisode e{.target = {.K = K, .mask = {visible, w, h}}, .initial = truth};
    if (with_ignore) e.target.ignore = {occluder, w, h};
    SearchConfig config;
    config.steps = 10;
    config.frame = {.width = 96, .height = 72};
    config.score = score;
    config.prior = prior;
    config.reward.sigma_c = 0;
    return refine_by_search(ctx(), std::span(&mesh, 1), std::span(&e, 1), config).at(0);
  };
  const auto moved_mm = [&](const SearchResult& r) { return glm::distance(r.pose.t, truth.t); };

  const SearchResult iou = refine(SearchScore::kReward, false);
  EXPECT_GT(iou.iou, iou.iou_initial);  // the IoU prefers a pose away from the truth
  EXPECT_GT(moved_mm(iou), 0.015 * truth.t.z);

  const StartPrior prior{.per_degree = 0.005, .per_pixel = 0.005, .per_depth_percent = 0.01};
  const SearchResult seen = refine(SearchScore::kVisibleCoverage, true, prior);
  EXPECT_GT(seen.score_initial, 0.99);  // the true pose covers the visible part and only it
  EXPECT_LT(moved_mm(seen), 0.005 * truth.t.z) << seen.steps << " steps";
  EXPECT_GE(seen.score, seen.score_initial);

  // Started lower and farther, the visible score brings it nearer: the target's pixels must be
  // covered.
  const Pose off{truth.R, truth.t * 1.06 + glm::dvec3(0, 0.03 * truth.t.z, 0)};
  SearchEpisode e{.target = {.K = K, .mask = {visible, w, h}, .ignore = {occluder, w, h}}, .initial = off};
  SearchConfig config;
  config.steps = 30;
  config.frame = {.width = 96, .height = 72};
  config.score = SearchScore::kVisibleCoverage;
  config.prior = prior;
  const SearchResult back = refine_by_search(ctx(), std::span(&mesh, 1), std::span(&e, 1), config).at(0);
  EXPECT_LT(glm::distance(back.pose.t, truth.t), 0.75 * glm::distance(off.t, truth.t));
  EXPECT_GT(back.score, back.score_initial + 0.1);

  // A prior that makes every move cost more than any gain keeps the start.
  const SearchResult held = refine(SearchScore::kVisibleCoverage, true, {.per_degree = 10, .per_pixel = 10, .per_depth_percent = 10});
  EXPECT_EQ(held.steps, 0);
  EXPECT_EQ(held.pose.t, truth.t);
}

}  // namespace
}  // namespace posefree
