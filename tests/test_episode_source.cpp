// Episode sources: random draws (with the noise curriculum), fixed lists, and initial poses from a BOP results file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <utility>

#include "envs/episode_source.h"
#include "tests/test_data.h"

namespace posefree {
namespace {

// Real frames (tests/test_data.h): LM-O's, else synthetic ones of the toy figure.
const BopDataset& data() {
  static const BopDataset d = testing::open_test_dataset(0.8);
  return d;
}

TEST(EpisodeSource, RandomDrawsComeFromTheAnnotationsWithTheirNoise) {
  const auto anns = data().annotations();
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

TEST(EpisodeSource, MinScaleBringsSomeStartsCloseToTheGroundTruth) {
  const auto anns = data().annotations();
  auto full = EpisodeSource::noisy_ground_truth(anns);
  auto scaled = EpisodeSource::noisy_ground_truth(anns, {}, 0.1);
  // Mean |z offset| and the share within 5 mm, over many draws: with sd 50 mm scaled by
  // u ~ U[0.1, 1] the mean is 0.55 of the full noise's (sqrt(2/pi) 50 = 39.9 mm).
  auto z_stats = [](EpisodeSource& source, uint64_t seed) {
    std::mt19937_64 rng(seed);
    double sum = 0;
    int close = 0, n = 4000;
    for (int i = 0; i < n; ++i) {
      const auto e = source.next(rng);
      const double dz = std::abs(e->initial.t.z - e->annotation->pose.t.z);
      sum += dz, close += dz < 5.0;
    }
    return std::pair(sum / n, double(close) / n);
  };
  const auto [full_mean, full_close] = z_stats(full, 4);
  const auto [scaled_mean, scaled_close] = z_stats(scaled, 4);
  EXPECT_NEAR(full_mean, 39.9, 2.0);
  EXPECT_NEAR(scaled_mean, 0.55 * 39.9, 2.0);
  EXPECT_GT(scaled_close, 1.5 * full_close);
  // min_scale 1 is the paper's noise, draw for draw.
  auto one = EpisodeSource::noisy_ground_truth(anns, {}, 1.0);
  std::mt19937_64 a(9), b(9);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(one.next(a)->initial.t, full.next(b)->initial.t);
  for (double bad : {0.0, -0.5, 1.5, std::nan("")})
    EXPECT_THROW(EpisodeSource::noisy_ground_truth(anns, {}, bad), std::invalid_argument) << bad;
}

TEST(EpisodeSource, ExtraAnnotationsAreDrawnWithTheirShare) {
  const auto anns = data().annotations();
  const std::vector<const BopAnnotation*> real(anns.begin(), anns.begin() + 10), extra(anns.begin() + 10, anns.end());
  const auto extra_rate = [&](double share) {
    auto source = EpisodeSource::noisy_ground_truth(real, {}, 1.0, extra, share);
    std::mt19937_64 rng(5);
    int from_extra = 0, n = 4000;
    for (int i = 0; i < n; ++i)
      from_extra += std::find(extra.begin(), extra.end(), source.next(rng)->annotation) != extra.end();
    return double(from_extra) / n;
  };
  EXPECT_NEAR(extra_rate(0.5), 0.5, 0.03);
  EXPECT_NEAR(extra_rate(0.2), 0.2, 0.03);
  EXPECT_EQ(extra_rate(0.0), 0.0);
  EXPECT_EQ(extra_rate(1.0), 1.0);
  // No extra annotations: the same draws as a source without them, whatever the share.
  auto plain = EpisodeSource::noisy_ground_truth(real), none = EpisodeSource::noisy_ground_truth(real, {}, 1.0, {}, 0.7);
  std::mt19937_64 a(3), b(3);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(plain.next(a)->initial.t, none.next(b)->initial.t);
  EXPECT_THROW(EpisodeSource::noisy_ground_truth(real, {}, 1.0, extra, 1.5), std::invalid_argument);
}

TEST(EpisodeSource, FixedListsRunOutInOrder) {
  const auto anns = data().annotations();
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
  const auto anns = data().annotations();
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

// Several estimates of one instance: refine takes them all, evaluation (BOP) the highest score.
TEST(EpisodeSource, StartsFromResultsKeepAllOrTheHighestScores) {
  const auto anns = data().annotations();
  const BopAnnotation& a = *anns[0];
  auto estimate = [&](double score, double dx, int line) {
    Pose p = a.pose;
    p.t.x += dx;
    return BopResult{.scene_id = a.scene_id, .im_id = a.im_id, .obj_id = a.obj_id, .score = score, .pose = p, .line = line};
  };
  const std::vector<BopResult> results = {estimate(0.2, 5, 2), estimate(0.9, 7, 3), estimate(0.5, 9, 4)};
  const auto all = starts_from_results(anns, results, Estimates::all);
  ASSERT_EQ(all.size(), 3u);
  for (const EpisodeStart& s : all) EXPECT_EQ(s.annotation, &a);
  EXPECT_DOUBLE_EQ(all[0].initial.t.x, a.pose.t.x + 5);  // file order

  const auto top = starts_from_results(anns, results, Estimates::top_by_score);
  ASSERT_EQ(top.size(), 1u);  // the image holds one instance of the object
  EXPECT_EQ(top[0].annotation, &a);
  EXPECT_DOUBLE_EQ(top[0].initial.t.x, a.pose.t.x + 7);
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
  EXPECT_THROW(EpisodeSource::fixed({{data().annotations()[0], nan}}), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
