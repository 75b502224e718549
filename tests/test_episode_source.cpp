// Episode sources: random draws, fixed lists, and initial poses from a BOP results file.
#include <gtest/gtest.h>

#include <sstream>

#include "envs/episode_source.h"

namespace posefree {
namespace {

const BopDataset& lmo() {
  static const BopDataset d = BopDataset::open({.root = POSEFREE_LMO_DIR, .min_visib_fract = 0.8});
  return d;
}

TEST(EpisodeSource, RandomDrawsComeFromTheAnnotationsWithTheirNoise) {
  const auto anns = lmo().annotations();
  auto source = EpisodeSource::noisy_ground_truth(anns);
  std::mt19937_64 a(1), b(1);
  for (int i = 0; i < 20; ++i) {
    const auto x = source.next(a), y = source.next(b);
    ASSERT_TRUE(x && y);
    EXPECT_EQ(x->annotation, y->annotation);
    EXPECT_EQ(x->initial.t, y->initial.t);
    EXPECT_NE(x->initial.t, x->annotation->pose.t);
    EXPECT_TRUE(is_valid_pose(x->initial));
  }
  EXPECT_THROW(EpisodeSource::noisy_ground_truth({}), std::invalid_argument);
}

TEST(EpisodeSource, FixedListsRunOutInOrder) {
  const auto anns = lmo().annotations();
  const auto starts = noisy_starts(anns, {}, 3);
  ASSERT_EQ(starts.size(), anns.size());
  EXPECT_EQ(noisy_starts(anns, {}, 3)[5].initial.t, starts[5].initial.t);
  auto source = EpisodeSource::fixed({starts[0], starts[1]});
  std::mt19937_64 rng;
  EXPECT_EQ(source.next(rng)->annotation, anns[0]);
  EXPECT_EQ(source.remaining(), 1u);
  EXPECT_EQ(source.next(rng)->annotation, anns[1]);
  EXPECT_FALSE(source.next(rng));
}

TEST(EpisodeSource, StartsFromResultsMatchTheirAnnotations) {
  const auto anns = lmo().annotations();
  std::vector<BopResult> results;
  for (int i : {4, 0, 7}) {
    Pose p = anns[i]->pose;
    p.t.x += 10;
    results.push_back({.scene_id = anns[i]->scene_id, .im_id = anns[i]->im_id, .obj_id = anns[i]->obj_id,
                       .pose = p, .line = i + 2});
  }
  results.push_back({.scene_id = 2, .im_id = 3, .obj_id = 99, .line = 9});  // object not kept: skipped
  const auto starts = starts_from_results(anns, results);
  ASSERT_EQ(starts.size(), 3u);
  EXPECT_EQ(starts[0].annotation, anns[4]);
  EXPECT_EQ(starts[1].annotation, anns[0]);
  EXPECT_DOUBLE_EQ(starts[2].initial.t.x, anns[7]->pose.t.x + 10);

  // An image id with no annotation of a kept object is an error naming the line.
  results.push_back({.scene_id = anns[0]->scene_id, .im_id = 999999, .obj_id = anns[0]->obj_id, .line = 12});
  try {
    starts_from_results(anns, results);
    FAIL() << "no error";
  } catch (const BopResultsError& e) {
    EXPECT_NE(std::string(e.what()).find("line 12"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("image 999999"), std::string::npos) << e.what();
  }
}

TEST(EpisodeSource, NanInAGivenPoseIsAnError) {
  std::istringstream csv(
      "scene_id,im_id,obj_id,score,R,t,time\n"
      "2,3,1,1,1 0 0 0 1 0 0 0 1,0 nan 500,-1\n");
  try {
    read_bop_results(csv, "init.csv");
    FAIL() << "no error";
  } catch (const BopResultsError& e) {
    EXPECT_NE(std::string(e.what()).find("init.csv:2"), std::string::npos) << e.what();
  }
  Pose nan;
  nan.t = {0, 0, std::nan("")};
  EXPECT_THROW(EpisodeSource::fixed({{lmo().annotations()[0], nan}}), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
