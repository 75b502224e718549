// Training configurations: TOML over the defaults, round trip, errors that name the key, and the
// configurations shipped in assets/.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "train/config.h"

namespace posefree {
namespace {

std::string error_of(const std::string& text) {
  try {
    parse_train_config(text, "run.toml");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

TEST(TrainConfig, DefaultsAreThePapersWhereTheyWorkOnTheCpu) {
  const TrainConfig c = parse_train_config("", "empty.toml");
  EXPECT_EQ(to_toml(c), to_toml(TrainConfig{}));  // one set of defaults: the structs'
  EXPECT_DOUBLE_EQ(c.ppo.lr, 3e-4);  // the paper's 1e-4 did not learn within the hour (config.h)
  EXPECT_DOUBLE_EQ(c.ppo.gamma, 0.9);
  EXPECT_EQ(c.run.eval_box, BoxSource::kTarget);
  EXPECT_EQ(c.env.observation.target_channel, TargetChannel::kBox);  // the paper's state
  EXPECT_DOUBLE_EQ(c.train_noise_min_scale, 1.0);  // the paper's noise for every episode
  EXPECT_DOUBLE_EQ(c.ppo.value_coef, 0.5);
  EXPECT_DOUBLE_EQ(c.ppo.entropy_coef, 0.001);
  EXPECT_EQ(c.ppo.batch, 256);
  EXPECT_EQ(c.vtrace.on_off_ratio, 4);
  EXPECT_EQ(c.env.max_steps, 50);
  EXPECT_DOUBLE_EQ(c.env.reward.iou_thr, 0.98);
  EXPECT_TRUE(c.network.discrete);
  EXPECT_TRUE(c.env.reward.continuous_f);  // the training defaults, for the reasons in config.cpp
  EXPECT_TRUE(c.env.reward.centre_difference);
  EXPECT_FALSE(RewardConfig{}.centre_difference);  // the environment's own default is the paper's
  EXPECT_EQ(c.imitation.iterations, 0);  // the paper's PPO unless a run asks for the teacher
  EXPECT_TRUE(c.run.objects.empty());    // every object of the dataset
}

TEST(TrainConfig, TeacherShareFallsLinearly) {
  ImitationConfig c{.teacher_start = 0.8, .teacher_end = 0.2, .teacher_iterations = 4};
  EXPECT_DOUBLE_EQ(teacher_share(c, 1), 0.8);
  EXPECT_DOUBLE_EQ(teacher_share(c, 2), 0.6);
  EXPECT_DOUBLE_EQ(teacher_share(c, 3), 0.4);
  EXPECT_DOUBLE_EQ(teacher_share(c, 4), 0.2);
  EXPECT_DOUBLE_EQ(teacher_share(c, 10), 0.2);
  c.teacher_iterations = 0;
  EXPECT_DOUBLE_EQ(teacher_share(c, 1), 0.2);
}

TEST(TrainConfig, FileOverridesAndRoundTrips) {
  const TrainConfig c = parse_train_config(
      "[ppo]\nlr = 5e-4\nweights_ema = 0.99\nepochs = 2\nhead_baselines = true\n[network]\nbackbone = \"flownet\"\nmask_head = true\n[env]\ntarget = \"mask_visib\"\n"
      "target_channel = \"mask\"\n"
      "box = \"visible\"\nbox_jitter = 0.05\n"
      "[run]\nseed = 12\neval_box = \"initial\"\nobjects = [1, 5, 6]\neval_repeats = 3\nminutes = 60\n"
      "extra_datasets = [\"synth\", \"more:test\"]\nextra_share = 0.25\n"
      "[imitation]\niterations = 30\nteacher = \"joint\"\ntemperature = 0.01\nmask_coef = 0.5\ncondition_on_student = true\n",
      "run.toml");
  EXPECT_DOUBLE_EQ(c.ppo.lr, 5e-4);
  EXPECT_DOUBLE_EQ(c.ppo.weights_ema, 0.99);
  EXPECT_EQ(c.ppo.epochs, 2);
  EXPECT_TRUE(c.ppo.head_baselines);
  EXPECT_EQ(c.run.eval_box, BoxSource::kInitial);
  EXPECT_EQ(c.network.backbone, "flownet");
  EXPECT_TRUE(c.network.mask_head);
  EXPECT_DOUBLE_EQ(c.imitation.mask_coef, 0.5);
  EXPECT_EQ(c.env.target, TargetSource::kMaskVisib);
  EXPECT_EQ(c.env.observation.target_channel, TargetChannel::kMask);
  EXPECT_EQ(c.env.box, BoxSource::kVisible);
  EXPECT_DOUBLE_EQ(c.env.box_jitter, 0.05);
  EXPECT_EQ(c.run.objects, (std::vector<int>{1, 5, 6}));
  EXPECT_EQ(c.imitation.iterations, 30);
  EXPECT_EQ(c.imitation.teacher, ActionScores::kJoint);
  EXPECT_DOUBLE_EQ(c.imitation.temperature, 0.01);
  EXPECT_TRUE(c.imitation.condition_on_student);
  EXPECT_EQ(c.ppo.batch, 256);  // untouched keys keep their defaults
  const TrainConfig back = parse_train_config(to_toml(c), "written.toml");
  EXPECT_EQ(to_toml(back), to_toml(c));
  EXPECT_EQ(back.run.seed, 12u);
  EXPECT_DOUBLE_EQ(back.ppo.lr, 5e-4);
  EXPECT_DOUBLE_EQ(back.ppo.weights_ema, 0.99);
  EXPECT_EQ(back.run.eval_box, BoxSource::kInitial);
  EXPECT_TRUE(back.ppo.head_baselines);
  EXPECT_EQ(back.env.observation.target_channel, TargetChannel::kMask);
  EXPECT_EQ(back.run.objects, c.run.objects);
  EXPECT_EQ(back.imitation.teacher, ActionScores::kJoint);
  EXPECT_TRUE(back.imitation.condition_on_student);
  EXPECT_TRUE(back.network.mask_head);
  EXPECT_EQ(back.run.eval_repeats, 3);
  EXPECT_DOUBLE_EQ(back.run.minutes, 60);
  EXPECT_EQ(back.run.extra_datasets, (std::vector<std::string>{"synth", "more:test"}));
  EXPECT_DOUBLE_EQ(back.run.extra_share, 0.25);
}

TEST(TrainConfig, LabelEveryRoundTrips) {
  const TrainConfig c = parse_train_config("[imitation]\niterations = 5\nlabel_every = 4\n", "run.toml");
  EXPECT_EQ(c.imitation.label_every, 4);
  EXPECT_EQ(parse_train_config(to_toml(c), "written.toml").imitation.label_every, 4);
  EXPECT_EQ(TrainConfig{}.imitation.label_every, 1);  // every state, as before the key existed
}

TEST(TrainConfig, BoxCoverageRoundTrips) {
  EXPECT_FALSE(TrainConfig{}.env.observation.box_coverage);  // the paper's point-sampled fill
  const TrainConfig c = parse_train_config("[env]\nbox_coverage = true\n", "run.toml");
  EXPECT_TRUE(c.env.observation.box_coverage);
  EXPECT_TRUE(parse_train_config(to_toml(c), "written.toml").env.observation.box_coverage);
}

TEST(TrainConfig, ShippedConfigurationsParse) {
  // docs/training.md's commands use these; a renamed key must not break them silently.
  const std::filesystem::path assets = POSEFREE_ASSETS_DIR;
  const TrainConfig ape = load_train_config(assets / "train_lmo_ape.toml");
  EXPECT_EQ(ape.run.objects, std::vector<int>{1});
  EXPECT_EQ(ape.env.observation.target_channel, TargetChannel::kBox);
  const TrainConfig mask = load_train_config(assets / "train_lmo_ape_mask.toml");
  EXPECT_EQ(mask.env.observation.target_channel, TargetChannel::kMask);
  EXPECT_DOUBLE_EQ(mask.ppo.target_kl, 0.02);
  EXPECT_TRUE(mask.ppo.head_baselines);
  const TrainConfig demo = load_train_config(assets / "demo_train.toml");
  EXPECT_EQ(demo.imitation.iterations, demo.run.iterations);  // the demo imitates throughout
  // The shipped policies' configurations (assets/policies/README.md) imitate throughout too.
  for (const char* name : {"ape_box", "ape_mask", "lmo_box_stage1", "lmo_box", "lmo_visible"}) {
    const TrainConfig p = load_train_config(assets / "policies" / (std::string(name) + ".toml"));
    EXPECT_EQ(p.imitation.iterations, p.run.iterations) << name;
    // All imitate the joint teacher (docs/training.md, "How far the teacher itself goes").
    EXPECT_EQ(p.imitation.teacher, ActionScores::kJoint) << name;
    EXPECT_EQ(p.run.objects.empty(), std::string(name).starts_with("lmo_")) << name;
  }
  // The box policies were trained on the box with sub-pixel edges (docs/training.md, "The box at
  // sub-pixel position"), not the paper's point-sampled fill; refine reads it from the checkpoint.
  for (const char* name : {"ape_box", "lmo_box_stage1", "lmo_box", "lmo_visible"})
    EXPECT_TRUE(load_train_config(assets / "policies" / (std::string(name) + ".toml")).env.observation.box_coverage)
        << name;
  // lmo_visible, for a segmentation's detections, shows the visible part's box with a detector's
  // errors and scores the whole rendered silhouette (docs/training.md).
  const TrainConfig visible = load_train_config(assets / "policies" / "lmo_visible.toml");
  EXPECT_EQ(visible.env.box, BoxSource::kVisible);
  EXPECT_EQ(visible.run.eval_box, BoxSource::kVisible);
  EXPECT_GT(visible.env.box_jitter, 0.0);
  EXPECT_EQ(visible.env.target, TargetSource::kRender);
  // lmo_box.toml resumes lmo_box_stage1.toml's run: the same run but for the labels, the weight
  // average and the budget.
  TrainConfig stage1 = load_train_config(assets / "policies" / "lmo_box_stage1.toml");
  const TrainConfig stage2 = load_train_config(assets / "policies" / "lmo_box.toml");
  EXPECT_FALSE(stage1.imitation.condition_on_student);
  EXPECT_TRUE(stage2.imitation.condition_on_student);
  EXPECT_GT(stage2.ppo.weights_ema, 0);
  EXPECT_GT(stage2.run.minutes, stage1.run.minutes);
  EXPECT_LE(stage2.run.minutes, 180);  // the budget the recipe was made for
  stage1.imitation.condition_on_student = true;
  stage1.ppo.weights_ema = stage2.ppo.weights_ema;
  stage1.run.minutes = stage2.run.minutes;
  EXPECT_EQ(to_toml(stage1), to_toml(stage2));
}

// New runs hold out a contiguous block of frames; a configuration stored by a run from before
// run.holdout existed still reads as the hashed split that run used, so `refine --heldout-of` of
// an old policy file refines exactly the frames it never saw.
TEST(TrainConfig, HoldoutDefaultsToABlockAndOldRunsKeepTheirHashedSplit) {
  const TrainConfig defaults = parse_train_config("", "defaults");
  EXPECT_EQ(defaults.run.holdout, Holdout::kBlock);
  EXPECT_GT(defaults.run.holdout_gap, 0);
  EXPECT_EQ(parse_train_config("[run]\nholdout = \"hashed\"\n", "file").run.holdout, Holdout::kHashed);
  EXPECT_EQ(parse_stored_train_config("[run]\ntest_fraction = 0.3\n", "old run").run.holdout, Holdout::kHashed);
  EXPECT_EQ(parse_stored_train_config(to_toml(defaults), "new run").run.holdout, Holdout::kBlock);
  EXPECT_NE(error_of("[run]\nholdout = \"random\"\n").find("run.holdout"), std::string::npos);
  EXPECT_NE(error_of("[run]\ntest_fraction = 0.5\nholdout_gap = 0.5\n").find("run.holdout_gap"), std::string::npos);
}

TEST(TrainConfig, ValidationBlockAndPatience) {
  const TrainConfig c = parse_train_config("[run]\nvalidation_fraction = 0.1\npatience = 6\n", "file");
  EXPECT_EQ(c.run.validation_fraction, 0.1);
  EXPECT_EQ(c.run.patience, 6);
  const TrainConfig again = parse_stored_train_config(to_toml(c), "stored");
  EXPECT_EQ(again.run.validation_fraction, 0.1);
  EXPECT_EQ(again.run.patience, 6);
  EXPECT_EQ(parse_train_config("", "defaults").run.validation_fraction, 0);  // none unless asked for
  const std::string alone = error_of("[run]\npatience = 3\n");
  EXPECT_NE(alone.find("run.patience stops on the validation block"), std::string::npos) << alone;
  EXPECT_NE(error_of("[run]\nvalidation_fraction = 0.7\n").find("run.validation_fraction"), std::string::npos);
  EXPECT_NE(error_of("[run]\nvalidation_fraction = 0.1\npatience = -1\n").find("run.patience"), std::string::npos);
}

TEST(TrainConfig, ErrorsNameTheKey) {
  EXPECT_NE(error_of("[ppo]\nlearning_rate = 1\n").find("unknown key ppo.learning_rate"), std::string::npos);
  EXPECT_NE(error_of("[ppo]\nepochs = \"four\"\n").find("ppo.epochs must be an integer"), std::string::npos);
  EXPECT_NE(error_of("[vtrace]\nrho_bar = 0.5\nc_bar = 1.0\n").find("vtrace.rho_bar"), std::string::npos);
  EXPECT_NE(error_of("[network]\nbackbone = \"resnet\"\n").find("network.backbone"), std::string::npos);
  EXPECT_NE(error_of("[ppo\nlr = 1\n").find("run.toml:1"), std::string::npos);
  const std::string box = error_of("[run]\neval_box = \"gt\"\n");
  EXPECT_NE(box.find("run.eval_box"), std::string::npos) << box;
  EXPECT_NE(box.find("target, initial or visible"), std::string::npos) << box;
  const std::string jitter = error_of("[env]\nbox_jitter = 1.5\n");
  EXPECT_NE(jitter.find("env.box_jitter must be in [0, 1)"), std::string::npos) << jitter;
  const std::string channel = error_of("[env]\ntarget_channel = \"depth\"\n");
  EXPECT_NE(channel.find("env.target_channel"), std::string::npos) << channel;
  EXPECT_NE(channel.find("box or mask"), std::string::npos) << channel;
  const std::string coverage = error_of("[env]\ntarget_channel = \"mask\"\nbox_coverage = true\n");
  EXPECT_NE(coverage.find("env.box_coverage draws the box channel"), std::string::npos) << coverage;
  EXPECT_NE(error_of("[noise]\ntrain_min_scale = 0\n").find("noise.train_min_scale"), std::string::npos);
  const std::string heads = error_of("[network]\ndiscrete = false\n[ppo]\nhead_baselines = true\n");
  EXPECT_NE(heads.find("ppo.head_baselines needs discrete actions"), std::string::npos) << heads;
  EXPECT_NE(error_of("[run]\nobjects = 1\n").find("run.objects must be an array of integers"), std::string::npos);
  EXPECT_NE(error_of("[run]\nobjects = [0]\n").find("run.objects"), std::string::npos);
  EXPECT_NE(error_of("[run]\nextra_datasets = \"synth\"\n").find("run.extra_datasets must be an array of strings"),
            std::string::npos);
  EXPECT_NE(error_of("[run]\nextra_share = 2\n").find("run.extra_share"), std::string::npos);
  EXPECT_NE(error_of("[run]\neval_repeats = 0\n").find("run.eval_repeats"), std::string::npos);
  EXPECT_NE(error_of("[run]\nminutes = -1\n").find("run.minutes"), std::string::npos);
  EXPECT_NE(error_of("[ppo]\nweights_ema = 1\n").find("ppo.weights_ema must be in [0, 1)"), std::string::npos);
  const std::string teacher = error_of("[imitation]\nteacher = \"all\"\n");
  EXPECT_NE(teacher.find("imitation.teacher"), std::string::npos) << teacher;
  EXPECT_NE(teacher.find("none, single or joint"), std::string::npos) << teacher;
  EXPECT_NE(error_of("[imitation]\nteacher = \"none\"\n").find("imitation.teacher"), std::string::npos);
  EXPECT_NE(error_of("[imitation]\ntemperature = -1\n").find("imitation.temperature"), std::string::npos);
  const std::string conditioned = error_of("[imitation]\ncondition_on_student = true\n");  // the single-op teacher
  EXPECT_NE(conditioned.find("imitation.condition_on_student needs imitation.teacher = \"joint\""), std::string::npos)
      << conditioned;
  EXPECT_NE(error_of("[network]\ndiscrete = false\n[imitation]\niterations = 5\n").find("discrete"),
            std::string::npos);
  const std::string mask_head = error_of("[network]\nmask_head = true\n");
  EXPECT_NE(mask_head.find("network.mask_head is trained by the imitation update"), std::string::npos) << mask_head;
  EXPECT_NE(error_of("[network]\nsegmenter = true\n").find("network.segmenter is trained by the imitation update"),
            std::string::npos);
  const std::string both = error_of("[network]\nsegmenter = true\nmask_head = true\n[imitation]\niterations = 5\n");
  EXPECT_NE(both.find("network.segmenter and network.mask_head are two ways to learn the mask"), std::string::npos)
      << both;
  EXPECT_NE(error_of("[imitation]\nmask_coef = -1\n").find("imitation.mask_coef"), std::string::npos);
  EXPECT_NE(error_of("[imitation]\nlabel_every = 0\n").find("imitation.label_every must be positive"),
            std::string::npos);
  const std::string baselines = error_of("[imitation]\nlabel_every = 4\n[ppo]\nhead_baselines = true\n");
  EXPECT_NE(baselines.find("imitation.label_every must be 1 with ppo.head_baselines"), std::string::npos) << baselines;
  EXPECT_THROW(load_train_config("/nonexistent/run.toml"), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
