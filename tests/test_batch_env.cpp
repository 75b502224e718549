// The batched environment on real frames (tests/test_data.h: LM-O's, else synthetic ones): termination, truncation and next-step autoreset,
// reproducibility, a reward IoU that ignores the zoom, the rewards and the bad-input errors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/mesh_lod.h"
#include "envs/batch_env.h"
#include "tests/error_message.h"
#include "tests/test_data.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

class BatchEnvTest : public testing::VulkanTest {
 protected:
  static const BopDataset& data() {
    static const BopDataset d = testing::open_test_dataset(0.8);
    return d;
  }
  // A LOD keeps these tests fast; the environment draws whatever mesh it is given.
  static const Mesh& mesh() {
    static const Mesh m = simplify_mesh(testing::object_mesh(), 2048);
    return m;
  }
  static EnvConfig small_config(int envs) {
    EnvConfig c;
    c.num_envs = envs;
    c.observation = {.width = 64, .height = 48};
    c.frame = {.width = 96, .height = 72};
    return c;
  }
  static std::vector<DiscreteAction> noops(int n) { return std::vector<DiscreteAction>(n); }
};

TEST_F(BatchEnvTest, GoalTerminatesAndTheNextStepResets) {
  const auto anns = data().annotations();
  // Two episodes start at the ground truth (IoU 1: goal at the first step), then two more.
  std::vector<EpisodeStart> starts;
  for (int i = 0; i < 4; ++i) starts.push_back({anns[i], anns[i]->pose});
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed(starts), small_config(2));
  env.reset();
  for (int i = 0; i < 2; ++i) {
    EXPECT_TRUE(env.infos()[i].reset);
    EXPECT_DOUBLE_EQ(env.infos()[i].iou, 1.0);
    EXPECT_EQ(env.start(i).annotation, anns[i]);
  }
  env.step(noops(2));
  for (int i = 0; i < 2; ++i) {
    const StepInfo& info = env.infos()[i];
    EXPECT_TRUE(env.terminated()[i]);
    EXPECT_FALSE(env.truncated()[i]);
    EXPECT_FALSE(info.reset);
    // r_I = f(1) - f(1) = 0, r_C = 1 (same centroid), r_G = 1: total 0 + 1 + 2 * 1.
    EXPECT_DOUBLE_EQ(info.reward.iou_term, 0.0);
    EXPECT_DOUBLE_EQ(info.reward.centre_term, 1.0);
    EXPECT_DOUBLE_EQ(info.reward.goal_term, 1.0);
    EXPECT_FLOAT_EQ(env.rewards()[i], 3.0f);
  }
  // Next step: the action is ignored, the episodes restart from the list's next starts.
  std::vector<DiscreteAction> big(2, {2, 2});
  env.step(big);
  for (int i = 0; i < 2; ++i) {
    const StepInfo& info = env.infos()[i];
    EXPECT_TRUE(info.reset);
    EXPECT_FALSE(env.terminated()[i] || env.truncated()[i]);
    EXPECT_EQ(env.rewards()[i], 0.0f);
    EXPECT_EQ(info.steps, 0);
    EXPECT_EQ(env.start(i).annotation, anns[2 + i]);
    EXPECT_EQ(env.pose(i).t, anns[2 + i]->pose.t);
  }
  env.step(noops(2));
  env.step(noops(2));  // the list is used up: both slots idle
  EXPECT_TRUE(env.all_idle());
  EXPECT_FALSE(env.infos()[0].active);
}

TEST_F(BatchEnvTest, TruncatesAtMaxStepsAndBootstrapsFromTheFinalObservation) {
  EnvConfig config = small_config(3);
  config.max_steps = 3;
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(data().annotations()), config);
  env.reset(11);
  for (int step = 1; step <= 3; ++step) {
    env.step(noops(3));
    for (int i = 0; i < 3; ++i) {
      if (env.terminated()[i]) GTEST_SKIP() << "a noisy start reached the goal by standing still";
      EXPECT_EQ(env.infos()[i].steps, step);
      EXPECT_EQ(bool(env.truncated()[i]), step == 3);
    }
  }
  // The truncated step's observation is the final state at the last pose (for bootstrapping).
  const std::vector<uint8_t> final_obs(env.observations().begin(), env.observations().end());
  const Pose final_pose = env.pose(0);
  env.step(noops(3));
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(env.infos()[i].reset);
    EXPECT_EQ(env.infos()[i].episode, 1u);
    EXPECT_FALSE(env.truncated()[i]);
  }
  EXPECT_NE(env.pose(0).t, final_pose.t);
  EXPECT_NE(final_obs, std::vector<uint8_t>(env.observations().begin(), env.observations().end()));
}

TEST_F(BatchEnvTest, SameSeedSameTrajectory) {
  auto run = [&](uint64_t seed) {
    BatchEnv env(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(data().annotations()),
                 small_config(4));
    env.reset(seed);
    std::mt19937 actions_rng(3);
    std::uniform_int_distribution<int> pick(0, kNumDiscreteActions - 1);
    std::vector<double> trace;
    std::vector<uint8_t> last_obs;
    for (int step = 0; step < 6; ++step) {
      std::vector<DiscreteAction> a(4);
      for (auto& x : a) x = {pick(actions_rng), pick(actions_rng)};
      env.step(a);
      for (int i = 0; i < 4; ++i) {
        trace.push_back(env.rewards()[i]);
        trace.push_back(env.pose(i).t.x);
        trace.push_back(env.pose(i).R[0][1]);
      }
    }
    last_obs.assign(env.observations().begin(), env.observations().end());
    return std::make_pair(trace, last_obs);
  };
  const auto a = run(5), b = run(5), c = run(6);
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.first, c.first);
}

TEST_F(BatchEnvTest, RewardIouDoesNotDependOnTheZoom) {
  // Same episodes and actions, two very different zoom windows: the states differ, the IoUs and
  // rewards do not (they are measured in the episode's fixed reward frame).
  const auto starts = noisy_starts(data().annotations(), {}, 21);
  auto run = [&](double zoom_scale) {
    EnvConfig config = small_config(3);
    config.zoom.scale = zoom_scale;
    BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed(starts), config);
    env.reset();
    std::vector<double> ious;
    std::vector<DiscreteAction> a{{1, 5}, {10, 2}, {6, 11}};
    for (int step = 0; step < 3; ++step) {
      env.step(a);
      for (int i = 0; i < 3; ++i) ious.push_back(env.infos()[i].iou), ious.push_back(env.rewards()[i]);
    }
    return std::make_pair(ious, std::vector<uint8_t>(env.observations().begin(), env.observations().end()));
  };
  const auto tight = run(1.2), wide = run(3.0);
  EXPECT_EQ(tight.first, wide.first);
  EXPECT_NE(tight.second, wide.second);
}

TEST_F(BatchEnvTest, RewardsFollowTheReportedTerms) {
  EnvConfig config = small_config(4);
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(data().annotations()), config);
  env.reset(2);
  std::vector<DiscreteAction> a{{2, 0}, {0, 6}, {9, 10}, {4, 3}};
  env.step(a);
  for (int i = 0; i < 4; ++i) {
    const StepInfo& info = env.infos()[i];
    const double f_before = iou_shaping(info.iou_before, config.reward);
    const double f_after = iou_shaping(info.iou, config.reward);
    EXPECT_NEAR(info.reward.iou_term, f_after - f_before, 1e-12);
    const double rc = info.centre_distance_px < 0 ? 0.0 : std::min(1.0, 1.0 / std::sqrt(info.centre_distance_px));
    EXPECT_NEAR(info.reward.centre_term, rc, 1e-12);
    EXPECT_NEAR(env.rewards()[i], info.reward.iou_term + info.reward.centre_term + 2.0 * info.reward.goal_term, 1e-5);
    EXPECT_EQ(info.reward.goal, info.iou >= 0.98);
  }
}

TEST_F(BatchEnvTest, ActionScoresAreWhatEachActionPaysWhenStepped) {
  // Every discrete action's score from each episode's state equals the reward of stepping another
  // environment from that same state with that action: after the reset and after a step. The
  // probe environment replays the same two starts on every reset.
  const auto anns = data().annotations();
  const auto two = noisy_starts(std::span(anns).first(2), {}, 21);
  const int n = kNumDiscreteActions * kNumDiscreteActions;
  std::vector<EpisodeStart> replayed;
  for (int k = 0; k < 2 * n + 4; ++k) replayed.insert(replayed.end(), two.begin(), two.end());
  EnvConfig config = small_config(2);
  config.action_scores = ActionScores::kJoint;
  BatchEnv scored(ctx(), data(), mesh(), EpisodeSource::fixed(replayed), config);
  scored.reset();
  ASSERT_EQ(scored.action_scores().size(), size_t(2 * n));
  EXPECT_EQ(scored.action_scores_valid()[0], 1);
  EXPECT_EQ(scored.action_scores_valid()[1], 1);
  const std::vector<float> at_reset(scored.action_scores().begin(), scored.action_scores().end());
  const std::vector<DiscreteAction> first{{2, 5}, {10, 0}};
  scored.step(first);
  const std::vector<float> after_step(scored.action_scores().begin(), scored.action_scores().end());

  BatchEnv probe(ctx(), data(), mesh(), EpisodeSource::fixed(replayed), small_config(2));
  for (int r = 0; r < kNumDiscreteActions; ++r)
    for (int t = 0; t < kNumDiscreteActions; ++t) {
      const std::vector<DiscreteAction> a(2, {r, t});
      probe.reset();
      probe.step(a);
      for (int i = 0; i < 2; ++i)
        EXPECT_EQ(at_reset[size_t(i) * n + kNumDiscreteActions * r + t], probe.rewards()[i]) << r << " " << t << " " << i;
      if ((kNumDiscreteActions * r + t) % 5 != 0) continue;  // after a step: every fifth action
      probe.reset();
      probe.step(first);
      probe.step(a);
      for (int i = 0; i < 2; ++i)
        EXPECT_EQ(after_step[size_t(i) * n + kNumDiscreteActions * r + t], probe.rewards()[i]) << r << " " << t << " " << i;
    }
  // The single-op scores are the joint ones with a no-op.
  config.action_scores = ActionScores::kSingle;
  BatchEnv single(ctx(), data(), mesh(), EpisodeSource::fixed(two), config);
  single.reset();
  ASSERT_EQ(single.action_scores().size(), size_t(2 * 2 * kNumDiscreteActions));
  for (int i = 0; i < 2; ++i)
    for (int a = 0; a < kNumDiscreteActions; ++a) {
      EXPECT_EQ(single.action_scores()[size_t(i) * 26 + a], at_reset[size_t(i) * n + kNumDiscreteActions * a]);
      EXPECT_EQ(single.action_scores()[size_t(i) * 26 + 13 + a], at_reset[size_t(i) * n + a]);
    }
  // Scores of different actions differ (the test would pass vacuously on a constant row).
  EXPECT_NE(at_reset[2], at_reset[kNumDiscreteActions * 9]);
}

TEST_F(BatchEnvTest, ActionScoresOfEpisodesThatEndAreNotValid) {
  const auto anns = data().annotations();
  const auto starts = noisy_starts(std::span(anns).first(2), {}, 3);
  EnvConfig config = small_config(2);
  config.max_steps = 1;
  config.action_scores = ActionScores::kSingle;
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed(starts), config);
  env.reset();
  env.step(noops(2));  // truncated: the next step resets them, so no action is taken from here
  for (int i = 0; i < 2; ++i) {
    EXPECT_TRUE(env.truncated()[i]);
    EXPECT_EQ(env.action_scores_valid()[i], 0);
    EXPECT_EQ(env.action_scores()[size_t(i) * 26 + 3], 0.0f);
  }
  env.set_action_scores(ActionScores::kNone);
  env.step(noops(2));
  EXPECT_TRUE(env.action_scores().empty());
}

TEST_F(BatchEnvTest, ScoringEveryKthStateGivesTheRowsOfScoringEveryState) {
  // With action_scores_every = 3 slot i's episode is scored at its steps n with (n + first_slot
  // + i) % 3 == 0, or where request_action_scores() asked for its next state; its row is then
  // exactly what scoring every state gives, and the others are not valid and zero. Both
  // environments take the same actions from the same starts, through an autoreset (max_steps 4).
  const auto anns = data().annotations();
  const auto starts = noisy_starts(std::span(anns).first(4), {}, 5);
  std::vector<EpisodeStart> replayed;
  for (int k = 0; k < 4; ++k) replayed.insert(replayed.end(), starts.begin(), starts.end());
  EnvConfig config = small_config(4);
  config.max_steps = 4;
  config.first_slot = 7;
  config.action_scores = ActionScores::kSingle;
  BatchEnv every(ctx(), data(), mesh(), EpisodeSource::fixed(replayed), config);
  config.action_scores_every = 3;
  BatchEnv third(ctx(), data(), mesh(), EpisodeSource::fixed(replayed), config);
  const int n = action_score_count(ActionScores::kSingle);
  every.reset();
  third.reset();
  int scored = 0, unscored = 0;
  const std::vector<uint8_t> requested{0, 1, 1, 0};  // before steps 5 and 6
  for (int step = 0; step < 9; ++step) {
    const bool asked = step == 5 || step == 6;
    if (step > 0) {
      std::vector<DiscreteAction> a;
      for (int i = 0; i < 4; ++i) a.push_back({(step + i) % kNumDiscreteActions, (3 * step + i) % kNumDiscreteActions});
      if (asked) third.request_action_scores(requested);
      every.step(a);
      third.step(a);
    }
    for (int i = 0; i < 4; ++i) {
      ASSERT_EQ(every.pose(i).t, third.pose(i).t) << "step " << step << " slot " << i;
      const StepInfo& info = third.infos()[i];
      const bool takes_a_step = every.action_scores_valid()[i] != 0;
      const bool due = (info.steps + 7 + i) % 3 == 0 || (asked && requested[i]);
      EXPECT_EQ(third.action_scores_valid()[i] != 0, takes_a_step && due) << "step " << step << " slot " << i;
      const auto row = [&](const BatchEnv& env) {
        return std::vector<float>(env.action_scores().begin() + size_t(i) * n,
                                  env.action_scores().begin() + size_t(i + 1) * n);
      };
      if (third.action_scores_valid()[i]) {
        EXPECT_EQ(row(third), row(every)) << "step " << step << " slot " << i;
        ++scored;
      } else {
        EXPECT_EQ(row(third), std::vector<float>(size_t(n), 0.f)) << "step " << step << " slot " << i;
        unscored += takes_a_step;
      }
    }
  }
  EXPECT_GT(scored, 6);
  EXPECT_GT(unscored, 2 * scored - 6);  // about two of every three states that take a step

  EXPECT_NE(testing::invalid_argument_message([&] { third.request_action_scores(std::vector<uint8_t>(3, 1)); })
                .find("3 score requests for 4 episodes"),
            std::string::npos);
  config.action_scores_every = 0;
  EXPECT_NE(testing::invalid_argument_message([&] { BatchEnv(ctx(), data(), mesh(), EpisodeSource::fixed(replayed), config); })
                .find("action_scores_every (0) must be positive"),
            std::string::npos);
}

TEST_F(BatchEnvTest, ObservationBatchHasOneRowPerEpisode) {
  EnvConfig config = small_config(2);
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(data().annotations()), config);
  env.reset(1);
  const auto obs = env.observations();
  ASSERT_EQ(obs.size(), size_t(2) * 48 * 64 * kStateChannels);
  for (int i = 0; i < 2; ++i) {
    size_t mask = 0, box = 0, observed = 0;
    for (size_t p = 0; p < size_t(48) * 64; ++p) {
      const uint8_t* px = &obs[(size_t(i) * 48 * 64 + p) * kStateChannels];
      mask += px[7] != 0, box += px[3] != 0, observed += px[0] + px[1] + px[2] != 0;
    }
    // The zoom holds the rendered object and the target box with room around them.
    EXPECT_GT(mask, 100u) << i;
    EXPECT_GT(box, 100u) << i;
    EXPECT_LT(box, size_t(48) * 64) << i;
    EXPECT_GT(observed, size_t(48) * 64 / 2) << i;
  }
}

TEST_F(BatchEnvTest, MaskTargetChannelShowsTheTargetSilhouette) {
  const auto anns = data().annotations();
  std::vector<EpisodeStart> starts;
  for (int i = 0; i < 2; ++i) starts.push_back({anns[i], anns[i]->pose});
  EnvConfig config = small_config(2);
  config.observation.target_channel = TargetChannel::kMask;
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed(starts), config);
  env.reset();
  // At the ground truth the rendered mask (channel 7) is the target's silhouette: the target
  // channel (rendered into the coarser reward frame, resampled) agrees with it but for the
  // outline. One large step right moves the render and leaves the target where it was.
  auto overlap = [&](int i) {
    size_t both = 0, either = 0;
    for (size_t p = 0; p < size_t(48) * 64; ++p) {
      const uint8_t* px = &env.observations()[(size_t(i) * 48 * 64 + p) * kStateChannels];
      const bool t = px[3] >= 128, r = px[7] != 0;
      both += t && r, either += t || r;
    }
    return double(both) / double(either);
  };
  for (int i = 0; i < 2; ++i) EXPECT_GT(overlap(i), 0.9) << i;
  std::vector<DiscreteAction> right(2, DiscreteAction{.rotation = 0, .translation = 2});
  env.step(right);
  env.step(right);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(overlap(i), 0.85) << i;
    EXPECT_NEAR(overlap(i), env.infos()[i].iou, 0.1) << i;  // the reward frame's IoU, the same idea
  }
}

// Pixels of episode i's state whose box channel (3) is set.
size_t box_pixels(const BatchEnv& env, int i) {
  const size_t pixels = size_t(env.config().observation.height) * env.config().observation.width;
  size_t n = 0;
  for (size_t p = 0; p < pixels; ++p) n += env.observations()[(size_t(i) * pixels + p) * kStateChannels + 3] != 0;
  return n;
}

// box = "visible" shows the annotation's bbox_visib, not the target's box, while the reward still
// scores the rendered whole silhouette; box_jitter moves the box's edges, the same for the same
// seed; an annotation without a bbox_visib is refused by name.
TEST_F(BatchEnvTest, VisibleBoxShowsTheVisiblePartsBoxAndJitterMovesIt) {
  const BopAnnotation& a = *data().annotations()[0];
  BopAnnotation left_half = a;  // as if the right half were hidden
  EnvConfig config = small_config(1);
  BatchEnv whole(ctx(), data(), mesh(), EpisodeSource::fixed({{&a, a.pose}}), config);
  whole.reset();
  const BoundingBox box = whole.target(0).box;
  left_half.bbox_visib = {box.x, box.y, box.width / 2, box.height};
  config.box = BoxSource::kVisible;
  BatchEnv visible(ctx(), data(), mesh(), EpisodeSource::fixed({{&left_half, a.pose}}), config);
  visible.reset();
  EXPECT_DOUBLE_EQ(visible.infos()[0].iou, 1.0);  // the target is still the whole silhouette
  const double share = double(box_pixels(visible, 0)) / double(box_pixels(whole, 0));
  EXPECT_GT(share, 0.35);
  EXPECT_LT(share, 0.65);

  config.box_jitter = 0.2;
  const auto jittered = [&](uint64_t seed) {
    BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed({{&left_half, a.pose}}), config);
    env.reset(seed);
    const auto obs = env.observations();
    return std::vector<uint8_t>(obs.begin(), obs.end());
  };
  const auto first = jittered(7);
  EXPECT_EQ(jittered(7), first);
  EXPECT_NE(jittered(8), first);
  const auto unjittered = visible.observations();
  EXPECT_NE(std::vector<uint8_t>(unjittered.begin(), unjittered.end()), first);

  BopAnnotation no_info = a;
  no_info.bbox_visib = {};
  config.box_jitter = 0;
  BatchEnv refuses(ctx(), data(), mesh(), EpisodeSource::fixed({{&no_info, a.pose}}), config);
  const std::string error = testing::invalid_argument_message([&] { refuses.reset(); });
  EXPECT_NE(error.find("has no bbox_visib"), std::string::npos) << error;
}

// A given target (a detection's mask) replaces the target source: the episode at the ground truth
// scores against the given mask, whose box the frame is centred on; a mask of the wrong size is
// refused by name.
TEST_F(BatchEnvTest, AGivenTargetReplacesTheTargetSource) {
  const BopAnnotation& a = *data().annotations()[0];
  const BopImage& image = data().image_of(a);
  BatchEnv rendered(ctx(), data(), mesh(), EpisodeSource::fixed({{&a, a.pose}}), small_config(1));
  rendered.reset();
  const BoundingBox box = rendered.target(0).box;
  auto given = std::make_shared<GivenTarget>();
  given->width = image.width, given->height = image.height, given->name = "the test's square";
  given->mask.assign(size_t(image.width) * image.height, 0);
  const BoundingBox square{box.x, box.y, box.width / 2, box.height / 2};  // inside the silhouette's box
  for (int y = square.y; y < square.y + square.height; ++y)
    for (int x = square.x; x < square.x + square.width; ++x) given->mask[size_t(y) * image.width + x] = 255;
  EpisodeStart start{&a, a.pose, given};
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed({start}), small_config(1));
  env.reset();
  EXPECT_EQ(env.target(0).box, square);
  EXPECT_LT(env.infos()[0].iou, 0.6);
  EXPECT_DOUBLE_EQ(rendered.infos()[0].iou, 1.0);

  given->mask.pop_back();
  BatchEnv refuses(ctx(), data(), mesh(), EpisodeSource::fixed({start}), small_config(1));
  const std::string error = testing::invalid_argument_message([&] { refuses.reset(); });
  EXPECT_NE(error.find("the test's square"), std::string::npos) << error;
}

// bench env splits a step by these timings: the state's device-timed render and composition are
// parts of the observation's wall time, and both are measured.
TEST_F(BatchEnvTest, TimingsSplitTheStateIntoRenderAndComposition) {
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(data().annotations()), small_config(2));
  env.reset(1);
  const std::vector<DiscreteAction> actions(2, DiscreteAction{.rotation = 1, .translation = 2});
  for (int k = 0; k < 3; ++k) env.step(actions);
  const EnvTimings& t = env.timings();
  EXPECT_GT(t.state_render, 0.0);
  EXPECT_GT(t.state_composition, 0.0);
  EXPECT_LE(t.state_render + t.state_composition, t.observation);
  EXPECT_LE(t.observation + t.render + t.reductions, t.total);
}

TEST_F(BatchEnvTest, ContinuousActions) {
  const auto anns = data().annotations();
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::fixed({{anns[0], anns[0]->pose}}), small_config(1));
  env.reset();
  env.step(std::vector<ContinuousAction>{{{1, 0, 0, 0}, {3.0, 0.0, 0.0}}});
  const double fx = data().images().front().K.fx;
  EXPECT_NEAR(env.pose(0).t.x / env.pose(0).t.z - anns[0]->pose.t.x / anns[0]->pose.t.z, 3.0 / fx, 1e-12);
  EXPECT_LT(env.infos()[0].iou, 1.0);
}

TEST_F(BatchEnvTest, BadInputGetsAClearError) {
  const auto anns = data().annotations();
  auto message = [](auto&& f) { return testing::invalid_argument_message(f); };
  BatchEnv env(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(anns), small_config(2));
  env.reset(0);
  EXPECT_NE(message([&] { env.step(noops(3)); }).find("3 actions for 2 episodes"), std::string::npos);
  const Pose before = env.pose(0);
  EXPECT_NE(message([&] { env.step(std::vector<DiscreteAction>{{1, 0}, {13, 0}}); }).find("episode 1"),
            std::string::npos);
  // Refused as a whole: episode 0's valid action was not applied either.
  EXPECT_TRUE(env.pose(0).R == before.R && env.pose(0).t == before.t);
  EXPECT_EQ(env.infos()[0].steps, 0);
  env.step(noops(2));
  EXPECT_EQ(env.infos()[0].steps, 1);
  EXPECT_NE(message([&] {
              env.step(std::vector<ContinuousAction>{{{1, 0, 0, 0}, {std::nan(""), 0, 0}}, {}});
            }).find("episode 0"), std::string::npos);
  if (testing::test_data().real) {  // LM-O's sample has no mask_visib files (synthetic data has)
    EnvConfig visib = small_config(1);
    visib.target = TargetSource::kMaskVisib;
    BatchEnv needs_masks(ctx(), data(), mesh(), EpisodeSource::noisy_ground_truth(anns), visib);
    EXPECT_NE(message([&] { needs_masks.reset(0); }).find("no mask_visib file"), std::string::npos);
  }
  Pose nan = anns[0]->pose;
  nan.R[0][0] = std::nan("");
  EXPECT_NE(message([&] { EpisodeSource::fixed({{anns[0], nan}}); }).find("not a finite"), std::string::npos);
}

}  // namespace
}  // namespace posefree
