// The batched search refiner on real LM-O frames: it raises the IoU and brings poses closer.
#include <gtest/gtest.h>

#include "engine/mesh_lod.h"
#include "envs/bop_dataset.h"
#include "envs/episode_source.h"
#include "envs/pose_metrics.h"
#include "envs/search_refiner.h"
#include "tests/lmo_data.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

class SearchRefinerTest : public testing::VulkanTest {};

TEST(SearchCandidates, JointAndSingleSets) {
  EXPECT_EQ(discrete_candidates(true).size(), 168u);   // 13 x 13 minus the no-op pair
  EXPECT_EQ(discrete_candidates(false).size(), 24u);   // 12 rotation ops + 12 translation ops
}

TEST_F(SearchRefinerTest, RaisesIouAndReducesProjectionError) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset lmo = BopDataset::open({.root = POSEFREE_LMO_DIR, .objects = {1}, .min_visib_fract = 0.8});
  const auto anns = lmo.annotations();
  const auto starts = noisy_starts(std::span(anns).first(4), {}, 4);
  const Intrinsics K = lmo.images().front().K;  // one camera for the whole LM-O sample
  std::vector<SearchEpisode> episodes;
  for (const auto& s : starts) episodes.push_back({.target = {.K = K, .pose = s.annotation->pose}, .initial = s.initial});

  SearchConfig config;
  config.steps = 12;
  config.frame = {.width = 96, .height = 72};
  const Mesh mesh = simplify_mesh(testing::ape(), 2048);
  int calls = 0;
  const auto results = refine_by_search(ctx(), std::span(&mesh, 1), episodes, config, [&](int, int, int) { ++calls; });
  EXPECT_GT(calls, 1);

  const auto model = ModelPoints::of(lmo.objects().at(1));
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

}  // namespace
}  // namespace posefree
