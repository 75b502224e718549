// The trainer's LibTorch parts: distributions, PPO loss terms against hand-computed values, the
// networks' shapes, checkpoints that resume to the same next update, and a short run that learns.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

#include "envs/synth.h"
#include "tests/error_message.h"
#include "tests/lmo_data.h"
#include "tests/scratch_dir.h"
#include "tests/tiny_train_config.h"
#include "tests/vk_test_env.h"
#include "train/checkpoint.h"
#include "train/losses.h"
#include "train/policy.h"
#include "train/trainer.h"
#include "train/weight_average.h"

namespace posefree {
namespace {

TEST(Distributions, CategoricalLogProbAndEntropy) {
  // logits (0, ln 3): p = (1/4, 3/4).
  const auto logits = torch::tensor({0.0f, std::log(3.0f)}).reshape({1, 2});
  EXPECT_NEAR(categorical_log_prob(logits, torch::tensor({int64_t(1)})).item<float>(), std::log(0.75), 1e-6);
  EXPECT_NEAR(categorical_log_prob(logits, torch::tensor({int64_t(0)})).item<float>(), std::log(0.25), 1e-6);
  // H = -(1/4 ln 1/4 + 3/4 ln 3/4) = 0.562335
  EXPECT_NEAR(categorical_entropy(logits).item<float>(), 0.562335, 1e-5);
  // Both heads: the joint log-probability is the sum, the entropy too (independent heads).
  PolicyOutput out{logits, logits, torch::zeros({1})};
  const auto a = torch::tensor({int64_t(1), int64_t(0)}).reshape({1, 2});
  EXPECT_NEAR(log_prob(out, torch::Tensor(), true, a).item<float>(), std::log(0.75 * 0.25), 1e-6);
  EXPECT_NEAR(entropy(out, torch::Tensor(), true).item<float>(), 2 * 0.562335, 1e-5);
  // A uniform 13-way head has entropy ln 13.
  EXPECT_NEAR(categorical_entropy(torch::zeros({1, 13})).item<float>(), std::log(13.0), 1e-5);
}

TEST(Distributions, SlotNoiseIsEachSlotsOwnAndSamplesTheDistributions) {
  // An episode's draws depend on its global slot, not on the batch it is in.
  const auto whole = slot_uniforms(7, 0, 8, 3, 4);
  EXPECT_TRUE(torch::equal(slot_uniforms(7, 4, 4, 3, 4), whole.narrow(0, 4, 4)));
  EXPECT_FALSE(torch::equal(slot_uniforms(7, 0, 8, 4, 4), whole));  // another step
  EXPECT_FALSE(torch::equal(slot_uniforms(8, 0, 8, 3, 4), whole));  // another seed
  // The discrete heads draw each action with its probability, the Gaussian N(mean, std).
  constexpr int64_t kRows = 40000;
  const auto u = slot_uniforms(1, 0, kRows, 0, action_draws(false));
  EXPECT_GT(u.min().item<double>(), 0.0);
  EXPECT_LT(u.max().item<double>(), 1.0);
  const auto probs = torch::tensor({0.5f, 0.0f, 0.2f, 0.3f});
  const PolicyOutput d{probs.log().expand({kRows, 4}), torch::tensor({0.9f, 0.1f}).log().expand({kRows, 2}),
                       torch::zeros({kRows})};
  const ActionSample s = sample_actions(d, torch::Tensor(), true, u.narrow(1, 0, action_draws(true)));
  const auto counts = torch::bincount(s.actions.select(1, 0), {}, 4).to(torch::kFloat64) / kRows;
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(counts[k].item<double>(), probs[k].item<double>(), 0.01) << k;
  EXPECT_NEAR(s.actions.select(1, 1).to(torch::kFloat64).mean().item<double>(), 0.1, 0.01);
  EXPECT_TRUE(torch::allclose(s.log_prob, log_prob(d, torch::Tensor(), true, s.actions)));
  const PolicyOutput c{torch::full({kRows, 4}, 1.0f), torch::zeros({kRows, 3}), torch::zeros({kRows})};
  const auto log_std = torch::full({kContinuousActionSize}, std::log(2.0f));
  const auto a = sample_actions(c, log_std, false, u).actions;
  EXPECT_NEAR(a.narrow(1, 0, 4).mean().item<double>(), 1.0, 0.02);
  EXPECT_NEAR((a - torch::cat({c.rotation, c.translation}, 1)).std().item<double>(), 2.0, 0.02);
  EXPECT_EQ(greedy_actions(d, true)[0][0].item<int64_t>(), 0);
}

TEST(Losses, PpoTermsMatchHandComputedValues) {
  // ratios 1.5 and 0.5, advantages +1 and -1, clip 0.2:
  //   min(1.5, 1.2) = 1.2;  min(-0.5, -0.8) = -0.8;  policy = -(1.2 - 0.8) / 2 = -0.2
  //   value = 0.5 * mean((1 - 0)^2, (2 - 0)^2) = 1.25;  entropy = mean(0.5, 1.5) = 1
  //   total = -0.2 + 0.5 * 1.25 - 0.001 * 1 = 0.424
  const auto old_lp = torch::zeros({2});
  const auto new_lp = torch::tensor({std::log(1.5f), std::log(0.5f)});
  const PpoLoss l = ppo_loss(new_lp, old_lp, torch::tensor({1.0f, -1.0f}), torch::tensor({1.0f, 2.0f}),
                             torch::zeros({2}), torch::tensor({0.5f, 1.5f}), 0.2, 0.5, 0.001);
  EXPECT_NEAR(l.policy.item<float>(), -0.2, 1e-6);
  EXPECT_NEAR(l.value.item<float>(), 1.25, 1e-6);
  EXPECT_NEAR(l.entropy.item<float>(), 1.0, 1e-6);
  EXPECT_NEAR(l.total.item<float>(), 0.424, 1e-6);
  EXPECT_DOUBLE_EQ(l.clip_fraction, 1.0);
  // Inside the clip range the surrogate is the plain ratio-weighted advantage.
  const PpoLoss inside = ppo_loss(torch::tensor({std::log(1.1f)}), torch::zeros({1}), torch::tensor({2.0f}),
                                  torch::zeros({1}), torch::zeros({1}), torch::zeros({1}), 0.2, 0.5, 0.001);
  EXPECT_NEAR(inside.policy.item<float>(), -2.2, 1e-5);
  EXPECT_DOUBLE_EQ(inside.clip_fraction, 0.0);
  // V-trace value loss: 0.5 * 0.5 * mean((1 - 3)^2, (2 - 2)^2) = 0.5
  EXPECT_NEAR(vtrace_value_loss(torch::tensor({1.0f, 2.0f}), torch::tensor({3.0f, 2.0f}), 0.5).item<float>(), 0.5, 1e-6);
  const auto n = normalize_advantages(torch::tensor({1.0f, 2.0f, 3.0f}));
  EXPECT_NEAR(n.mean().item<float>(), 0.0, 1e-6);
  EXPECT_NEAR(n.std().item<float>(), 1.0, 1e-5);
}

TEST(Losses, PerHeadSurrogatesEachClipTheirOwnRatio) {
  // One sample; rotation ratio 1.5 with advantage +1, translation ratio 1.1 with advantage +2:
  //   rotation min(1.5, 1.2) * 1 = 1.2 (clipped); translation min(1.1, 1.1) * 2 = 2.2
  //   policy = -(1.2 + 2.2) = -3.4; clip fraction 1 of 2 surrogates; approx KL = -ln(1.5 * 1.1)
  // The joint surrogate of the same action would clip the product 1.65 instead.
  const Surrogate heads[] = {{torch::tensor({std::log(1.5f)}), torch::zeros({1}), torch::tensor({1.0f})},
                             {torch::tensor({std::log(1.1f)}), torch::zeros({1}), torch::tensor({2.0f})}};
  const PpoLoss l = ppo_loss(heads, torch::zeros({1}), torch::zeros({1}), torch::zeros({1}), 0.2, 0.5, 0.001);
  EXPECT_NEAR(l.policy.item<float>(), -3.4, 1e-5);
  EXPECT_DOUBLE_EQ(l.clip_fraction, 0.5);
  EXPECT_NEAR(l.approx_kl, -std::log(1.5 * 1.1), 1e-6);
  // Gradients reach both heads' log-probabilities (inside the clip range only).
  auto rotation = torch::tensor({std::log(1.05f)}).requires_grad_(true);
  auto translation = torch::tensor({std::log(1.1f)}).requires_grad_(true);
  const Surrogate live[] = {{rotation, torch::zeros({1}), torch::tensor({1.0f})},
                            {translation, torch::zeros({1}), torch::tensor({2.0f})}};
  ppo_loss(live, torch::zeros({1}), torch::zeros({1}), torch::zeros({1}), 0.2, 0.5, 0.0).total.backward();
  EXPECT_NEAR(rotation.grad().item<float>(), -1.05, 1e-5);     // -d(ratio * A)/d log p = -ratio * A
  EXPECT_NEAR(translation.grad().item<float>(), -2.2, 1e-5);
}

TEST(Losses, ImitationLossMatchesHandComputedValues) {
  // Two heads of 2 ops (the loss does not care how many), two states.
  // Rotation logits (0, ln 3): pi = (1/4, 3/4); teacher (1/2, 1/2) and (1, 0):
  //   CE = -(1/2 ln 1/4 + 1/2 ln 3/4) = 0.836988 and -ln 1/4 = 1.386294; mean 1.111641
  //   KL = CE - H(teacher) = 0.836988 - ln 2 = 0.143841 and 1.386294 - 0; mean 0.765068
  //   argmax pi = op 1: teacher rates it best in state 0 (a tie), not in state 1: agreement 1/2
  // Translation logits (0, 0): pi = (1/2, 1/2); teacher (0, 1) twice: CE = KL = ln 2, argmax pi =
  //   op 0 (ties go to the first), which the teacher does not rate best: agreement 0.
  const auto rot = torch::tensor({0.0f, std::log(3.0f), 0.0f, std::log(3.0f)}).reshape({2, 2});
  const auto trans = torch::zeros({2, 2});
  const auto teacher_rot = torch::tensor({0.5f, 0.5f, 1.0f, 0.0f}).reshape({2, 2});
  const auto teacher_trans = torch::tensor({0.0f, 1.0f, 0.0f, 1.0f}).reshape({2, 2});
  const ImitationLoss l = imitation_loss(rot, trans, teacher_rot, teacher_trans);
  EXPECT_NEAR(l.total.item<float>(), 1.111641 + std::log(2.0), 1e-5);
  EXPECT_NEAR(l.kl_rotation, 0.765068, 1e-5);
  EXPECT_NEAR(l.kl_translation, std::log(2.0), 1e-5);
  EXPECT_DOUBLE_EQ(l.agreement_rotation, 0.5);
  EXPECT_DOUBLE_EQ(l.agreement_translation, 0.0);
  // The gradient of a head's cross-entropy is (pi - p) / N per logit.
  auto live = torch::zeros({1, 2}).requires_grad_(true);
  imitation_loss(live, torch::zeros({1, 2}), torch::tensor({1.0f, 0.0f}).reshape({1, 2}),
                 torch::tensor({0.5f, 0.5f}).reshape({1, 2})).total.backward();
  EXPECT_NEAR(live.grad()[0][0].item<float>(), 0.5 - 1.0, 1e-6);
  EXPECT_NEAR(live.grad()[0][1].item<float>(), 0.5 - 0.0, 1e-6);
}

TEST(Losses, MaskLossMatchesHandComputedValues) {
  // Logits (0, ln 3) over a 1 x 2 grid; the 2 x 4 crop averages to (1/2, 1) over its 2 x 2 blocks:
  //   BCE(0, 1/2) = ln 2 = 0.693147; BCE(ln 3, 1) = -ln sigmoid(ln 3) = -ln 3/4 = 0.287682
  //   mean 0.490415; the gradient per logit is (sigmoid(x) - y) / 2: (0, -0.125).
  auto logits = torch::tensor({0.0f, std::log(3.0f)}).reshape({1, 1, 2}).requires_grad_(true);
  const auto crops = torch::tensor({255, 0, 255, 255, 0, 255, 255, 255}, torch::kUInt8).reshape({1, 2, 4});
  const auto loss = mask_loss(logits, crops);
  EXPECT_NEAR(loss.item<float>(), 0.490415, 1e-5);
  loss.backward();
  EXPECT_NEAR(logits.grad()[0][0][0].item<float>(), 0.0, 1e-6);
  EXPECT_NEAR(logits.grad()[0][0][1].item<float>(), -0.125, 1e-6);
}

TEST(Network, HeadsHaveTheDocumentedShapes) {
  const auto states = torch::randint(0, 255, {3, 48, 64, 8}).to(torch::kUInt8);
  for (const char* backbone : {"light", "medium", "flownet"}) {
    PolicyNet discrete(NetworkConfig{.backbone = backbone}, 64, 48);
    const PolicyOutput d = discrete->forward(states);
    EXPECT_EQ(d.rotation.sizes(), (std::vector<int64_t>{3, 13})) << backbone;
    EXPECT_EQ(d.translation.sizes(), (std::vector<int64_t>{3, 13})) << backbone;
    EXPECT_EQ(d.value.sizes(), (std::vector<int64_t>{3})) << backbone;
    EXPECT_FALSE(d.mask.defined()) << backbone;
    PolicyNet with_mask(NetworkConfig{.backbone = backbone, .mask_head = true}, 64, 48);
    EXPECT_EQ(with_mask->forward(states).mask.sizes(), (std::vector<int64_t>{3, 12, 16})) << backbone;
    PolicyNet segmenting(NetworkConfig{.backbone = backbone, .segmenter = true}, 64, 48);
    EXPECT_EQ(segmenting->forward(states).mask.sizes(), (std::vector<int64_t>{3, 48, 64})) << backbone;
  }
  // Any state size, odd halves included.
  PolicyNet odd(NetworkConfig{.segmenter = true}, 50, 38);
  EXPECT_EQ(odd->forward(torch::zeros({2, 38, 50, 8}, torch::kUInt8)).mask.sizes(), (std::vector<int64_t>{2, 38, 50}));
  PolicyNet continuous(NetworkConfig{.discrete = false}, 64, 48);
  const PolicyOutput c = continuous->forward(states);
  EXPECT_EQ(c.rotation.sizes(), (std::vector<int64_t>{3, 4}));
  EXPECT_EQ(c.translation.sizes(), (std::vector<int64_t>{3, 3}));
  const ActionSample s = sample_actions(c, continuous->log_std, false, slot_uniforms(1, 0, 3, 0, action_draws(false)));
  EXPECT_EQ(s.actions.sizes(), (std::vector<int64_t>{3, 7}));
  EXPECT_TRUE(torch::isfinite(s.log_prob).all().item<bool>());
}

TEST(Network, SegmenterReadsTheObservedChannelsAndOnlyTheMaskLossTrainsIt) {
  torch::manual_seed(3);
  PolicyNet net(NetworkConfig{.segmenter = true}, 64, 48);
  auto states = torch::randint(0, 255, {2, 48, 64, 8}).to(torch::kUInt8);
  const PolicyOutput before = net->forward(states);
  // The rendered channels (4-7) do not reach the mask; the observed ones (0-3) do.
  auto rendered = states.clone();
  rendered.slice(3, 4, 8).fill_(0);
  EXPECT_TRUE(torch::equal(net->forward(rendered).mask, before.mask));
  auto observed = states.clone();
  observed.slice(3, 0, 3).fill_(0);
  EXPECT_FALSE(torch::equal(net->forward(observed).mask, before.mask));
  // The policy's heads read the prediction, but their losses leave the segmenter's weights alone.
  const auto grad_of_segmenter = [&](const torch::Tensor& loss) {
    net->zero_grad();
    loss.backward();
    double sum = 0;
    for (const auto& p : net->named_parameters())
      if (p.key().rfind("segmenter.", 0) == 0 && p.value().grad().defined()) sum += p.value().grad().abs().sum().item<double>();
    return sum;
  };
  const PolicyOutput out = net->forward(states);
  EXPECT_EQ(grad_of_segmenter(out.rotation.sum() + out.value.sum()), 0.0);
  const auto crops = torch::randint(0, 2, {2, 48, 64}).mul(255).to(torch::kUInt8);
  EXPECT_GT(grad_of_segmenter(mask_loss(out.mask, crops)), 0.0);
}

TEST(WeightAverage, MovesTowardsTheWeightsByOneMinusDecay) {
  const NetworkConfig config;
  PolicyNet net(config, 32, 24);
  PolicyNet average = weight_copy(net);
  const auto p = net->parameters(), a = average->parameters();
  ASSERT_EQ(p.size(), a.size());
  for (size_t i = 0; i < p.size(); ++i) {
    EXPECT_TRUE(torch::equal(p[i], a[i])) << "parameter " << i;  // a copy to start from
    EXPECT_FALSE(a[i].requires_grad());
  }
  torch::NoGradGuard no_grad;
  for (auto& t : a) t.fill_(0);
  for (auto& t : p) t.fill_(1);
  update_weight_average(average, net, 0.75);  // 0.75 x 0 + 0.25 x 1
  for (auto& t : p) t.fill_(3);
  update_weight_average(average, net, 0.75);  // 0.75 x 0.25 + 0.25 x 3 = 0.9375
  for (const auto& t : a) EXPECT_TRUE(torch::allclose(t, torch::full_like(t, 0.9375)));
  EXPECT_TRUE(torch::equal(p[0], torch::full_like(p[0], 3)));  // the network itself is untouched
  EXPECT_THROW(update_weight_average(average, net, 1.0), std::invalid_argument);
}

class TrainerTest : public testing::VulkanTest {
 protected:
  // A small synthetic dataset of the shipped toy figure, made once per test binary.
  static const std::filesystem::path& dataset_dir() {
    static const std::filesystem::path dir = [] {
      const auto d = std::filesystem::temp_directory_path() / ("posefree_train_test_" + std::to_string(::getpid()));
      vulkan::Context& ctx = testing::shared_context();
      write_synthetic_dataset(ctx, {.mesh = std::string(POSEFREE_ASSETS_DIR) + "/toy_figure.ply", .out = d,
                                    .overwrite = true, .images = 48, .seed = 5});
      return d;
    }();
    return dir;
  }
  static const BopDataset& dataset() {
    static const BopDataset d = BopDataset::open({.root = dataset_dir(), .split = "train", .min_visib_fract = 0.5});
    return d;
  }
  static TrainConfig tiny() { return testing::tiny_train_config(); }
};

TEST_F(TrainerTest, CheckpointResumesToTheSameNextUpdate) {
  testing::ScratchDir dir("posefree_ckpt");
  Trainer a(ctx(), dataset(), tiny(), dir.path() / "a");
  a.iterate();
  const auto after_first = a.parameters();
  std::filesystem::create_directories(dir.path() / "a");
  const auto checkpoint = dir.path() / "a" / "checkpoint.pt";
  a.save_checkpoint(checkpoint);
  EXPECT_FALSE(std::filesystem::exists(checkpoint.string() + ".tmp"));
  const auto m = a.iterate();
  EXPECT_GT(m.vtrace_updates, 0);
  const auto after_second = a.parameters();

  Trainer b(ctx(), dataset(), tiny(), dir.path() / "b");
  EXPECT_NE(b.parameters(), after_first);
  b.load_checkpoint(checkpoint);
  EXPECT_EQ(b.iteration(), 1);
  EXPECT_EQ(b.parameters(), after_first);  // round trip
  b.iterate();
  EXPECT_EQ(b.parameters(), after_second);  // the same next update, off-policy part included
  EXPECT_NE(after_second, after_first);

  std::ofstream(dir.path() / "broken.pt") << "not a checkpoint";
  EXPECT_THROW(b.load_checkpoint(dir.path() / "broken.pt"), std::invalid_argument);
}

TEST_F(TrainerTest, PolicyFileHoldsTheNetworkAndConfigurationButCannotResume) {
  testing::ScratchDir dir("posefree_policy_file");
  Trainer a(ctx(), dataset(), tiny(), dir.path() / "a");
  a.iterate();
  std::filesystem::create_directories(dir.path() / "a");
  const auto checkpoint = dir.path() / "a" / "checkpoint.pt", policy = dir.path() / "a" / "policy.pt";
  a.save_checkpoint(checkpoint);
  a.save_policy(policy);
  // What refine and eval read: the same network and configuration from either file.
  const TrainedPolicy from_checkpoint = load_policy(checkpoint), from_policy = load_policy(policy);
  EXPECT_EQ(to_toml(from_policy.config), to_toml(from_checkpoint.config));
  // The checkpoint's network exactly; the policy file's, rounded to half precision and computed in float.
  const auto p = from_policy.net->parameters(), q = from_checkpoint.net->parameters();
  ASSERT_EQ(p.size(), q.size());
  for (size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(p[i].scalar_type(), torch::kFloat) << "parameter " << i;
    EXPECT_TRUE(torch::equal(p[i], q[i].to(torch::kHalf).to(torch::kFloat))) << "parameter " << i;
  }
  // Without Adam's state and in half precision: a sixth of the checkpoint.
  EXPECT_LT(std::filesystem::file_size(policy), std::filesystem::file_size(checkpoint) / 5);
  Trainer b(ctx(), dataset(), tiny(), dir.path() / "b");
  const std::string message = testing::invalid_argument_message([&] { b.load_checkpoint(policy); });
  EXPECT_NE(message.find("is a policy file"), std::string::npos) << message;
}

TEST_F(TrainerTest, WeightAverageIsThePolicyFileAndResumesExactly) {
  testing::ScratchDir dir("posefree_weights_ema");
  TrainConfig c = tiny();
  c.ppo.weights_ema = 0.5;
  // A file's network, rounded to the policy file's half precision (a checkpoint is in float).
  const auto weights = [](const std::filesystem::path& file) {
    std::vector<float> out;
    for (const auto& p : load_policy(file).net->parameters()) {
      const auto f = p.to(torch::kHalf).to(torch::kFloat).contiguous().reshape({-1});
      out.insert(out.end(), f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
    }
    return out;
  };
  Trainer a(ctx(), dataset(), c, dir.path() / "a");
  a.iterate();
  std::filesystem::create_directories(dir.path() / "a");
  const auto checkpoint = dir.path() / "a" / "checkpoint.pt";
  a.save_checkpoint(checkpoint);
  a.iterate();
  a.save_policy(dir.path() / "a" / "policy.pt");
  // The policy file holds the average, not the live weights the rollouts use (those are the
  // checkpoint's network).
  EXPECT_NE(weights(dir.path() / "a" / "policy.pt"), weights(checkpoint));
  // Resumed, the average continues from the checkpoint's: the same policy after the same update.
  Trainer b(ctx(), dataset(), c, dir.path() / "b");
  b.load_checkpoint(checkpoint);
  b.iterate();
  std::filesystem::create_directories(dir.path() / "b");
  b.save_policy(dir.path() / "b" / "policy.pt");
  EXPECT_EQ(weights(dir.path() / "b" / "policy.pt"), weights(dir.path() / "a" / "policy.pt"));
  // Without the average, the policy file is the live network; a run that starts averaging when
  // it resumes such a checkpoint starts the average there.
  c.ppo.weights_ema = 0;
  Trainer plain(ctx(), dataset(), c, dir.path() / "plain");
  plain.iterate();
  std::filesystem::create_directories(dir.path() / "plain");
  const auto plain_checkpoint = dir.path() / "plain" / "checkpoint.pt";
  plain.save_checkpoint(plain_checkpoint);
  plain.save_policy(dir.path() / "plain" / "policy.pt");
  EXPECT_EQ(weights(dir.path() / "plain" / "policy.pt"), weights(plain_checkpoint));
  c.ppo.weights_ema = 0.5;
  Trainer averaged(ctx(), dataset(), c, dir.path() / "averaged");
  averaged.load_checkpoint(plain_checkpoint);
  std::filesystem::create_directories(dir.path() / "averaged");
  averaged.save_policy(dir.path() / "averaged" / "policy.pt");
  EXPECT_EQ(weights(dir.path() / "averaged" / "policy.pt"), weights(plain_checkpoint));
}

TEST_F(TrainerTest, KlEarlyStopSkipsTheRestOfTheUpdate) {
  // tiny(): 4 x 8 = 32 samples, minibatches of 16, 2 epochs: 4 minibatch steps without a stop.
  testing::ScratchDir dir("posefree_kl");
  TrainConfig c = tiny();
  c.ppo.lr = 0.05;  // a step this large moves the policy far past any small KL target
  Trainer full(ctx(), dataset(), c, dir.path() / "full");
  EXPECT_EQ(full.iterate().ppo_updates, 4);
  c.ppo.target_kl = 1e-4;
  Trainer stopped(ctx(), dataset(), c, dir.path() / "stopped");
  const auto m = stopped.iterate();
  // The first minibatch is measured against the unchanged policy (KL 0) and taken; the next one
  // sees the moved policy and stops the update.
  EXPECT_GE(m.ppo_updates, 1);
  EXPECT_LT(m.ppo_updates, 4);
  EXPECT_EQ(m.vtrace_updates, std::max(1, m.ppo_updates / c.vtrace.on_off_ratio));
}

TEST_F(TrainerTest, HeadBaselinesChangeTheUpdateNotTheRollout) {
  // Same seeds: the same rollout (the single-op scoring beside each step changes no episode), but
  // per-head surrogates with their own baselines give a different update.
  testing::ScratchDir dir("posefree_heads");
  TrainConfig c = tiny();
  Trainer joint(ctx(), dataset(), c, dir.path() / "joint");
  c.ppo.head_baselines = true;
  Trainer heads(ctx(), dataset(), c, dir.path() / "heads");
  EXPECT_EQ(joint.parameters(), heads.parameters());
  const auto a = joint.iterate(), b = heads.iterate();
  EXPECT_EQ(a.episode_return, b.episode_return);
  EXPECT_EQ(a.mean_iou, b.mean_iou);
  EXPECT_NE(joint.parameters(), heads.parameters());
  EXPECT_TRUE(std::isfinite(b.policy_loss) && std::isfinite(b.value_loss));
  EXPECT_EQ(b.ppo_updates, 4);
}

TEST_F(TrainerTest, LabellingEveryKthStateKeepsTheRolloutAndTheTeachersShare) {
  // Same seeds: the teacher scores the steps it leads whatever label_every says, so the episodes
  // are the same and so is its share of steps; only the labels, and with them the update's
  // minibatches (epochs x the new labels), are fewer.
  testing::ScratchDir dir("posefree_label_every");
  TrainConfig c = tiny();
  c.imitation.iterations = 2;
  c.imitation.teacher_start = c.imitation.teacher_end = 0.5;
  c.imitation.batch = 4;
  Trainer every(ctx(), dataset(), c, dir.path() / "every");
  c.imitation.label_every = 3;
  Trainer third(ctx(), dataset(), c, dir.path() / "third");
  const auto a = every.iterate(), b = third.iterate();
  EXPECT_EQ(a.phase, "imitation");
  EXPECT_EQ(a.episode_return, b.episode_return);
  EXPECT_EQ(a.mean_iou, b.mean_iou);
  EXPECT_GT(a.teacher_steps, 0.2);
  EXPECT_EQ(a.teacher_steps, b.teacher_steps);
  EXPECT_LT(b.imitation_updates, a.imitation_updates);
  EXPECT_GT(b.imitation_updates, a.imitation_updates / 3);  // the teacher's steps are labelled too
}

TEST_F(TrainerTest, MaskHeadAndSegmenterLearnTheTargetCropsBesideImitation) {
  // tiny(): 32 samples an iteration; minibatches of 16 over 4 epochs: 8 imitation steps each.
  for (const bool segmenter : {false, true}) {
    testing::ScratchDir dir("posefree_mask_head");
    TrainConfig c = tiny();
    c.network.mask_head = !segmenter;
    c.network.segmenter = segmenter;
    c.imitation = {.iterations = 4, .epochs = 4, .batch = 16};
    Trainer trainer(ctx(), dataset(), c, dir.path());
    std::vector<double> losses;
    for (int i = 0; i < c.imitation.iterations; ++i) {
      const IterationMetrics m = trainer.iterate();
      EXPECT_EQ(m.phase, "imitation");
      losses.push_back(m.mask_loss);
    }
    // Binary cross-entropy starts near ln 2 (logits near 0) and falls as the head learns where
    // the object is; crops that were all zero (no label) would drive it to 0 at once.
    EXPECT_GT(losses.front(), 0.3) << "segmenter " << segmenter;
    EXPECT_LT(losses.back(), losses.front() - 0.05) << "segmenter " << segmenter;
  }
}

// The smoke test of learning, on real data: LM-O's ape, trained on part of the frames from the
// paper's noise, and the greedy policy evaluated on the held-out frames. The no-op policy keeps
// every initial pose, so its final IoU is the initial IoU; the trained policy must beat it by a
// clear margin. Fixed seeds; registered as its own ctest entry (test_train_learns, without
// validation layers). Measured: 0.58-0.70 against the no-op policy's 0.391.
TEST_F(TrainerTest, ShortRunBeatsTheNoOpPolicyOnHeldOutPoses) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset lmo = BopDataset::open({.root = testing::lmo_dir(), .objects = {1}, .min_visib_fract = 0.5});
  TrainConfig c;  // 16 environments, 50-step episodes, the light network
  c.run.iterations = 20;
  c.run.threads = 1;  // ctest runs the two learning tests side by side on 2 cores (LP_NUM_THREADS=1 too)
  // Held-out images by hash, the split this smoke test was calibrated on: it checks that 20
  // iterations of PPO learn at all, which with the block split's 20% fewer training frames and
  // other episodes they did not within the margin (training IoU 0.33 -> 0.33).
  c.run.holdout = Holdout::kHashed;
  c.run.eval_episodes = 33;
  c.run.eval_steps = 20;
  testing::ScratchDir dir("posefree_learns");
  Trainer trainer(ctx(), lmo, c, dir.path());
  IterationMetrics before;
  trainer.evaluate(before);
  std::vector<double> final_iou;  // of the training episodes, per iteration
  for (int i = 0; i < c.run.iterations; ++i) final_iou.push_back(trainer.iterate().final_iou);
  const double first_iou = std::accumulate(final_iou.begin(), final_iou.begin() + 5, 0.0) / 5;
  const double last_iou = std::accumulate(final_iou.end() - 5, final_iou.end(), 0.0) / 5;
  IterationMetrics after;
  trainer.evaluate(after);
  std::printf("held-out final IoU: no-op %.3f, untrained %.3f, trained %.3f; training episodes %.3f -> %.3f\n",
              after.heldout.iou_initial, before.heldout.iou, after.heldout.iou, first_iou, last_iou);
  EXPECT_EQ(after.heldout.iou_initial, before.heldout.iou_initial);  // the same held-out starts
  const double kMargin = 0.05;  // IoU; the no-op policy's is about 0.39 here
  EXPECT_GT(after.heldout.iou, after.heldout.iou_initial + kMargin);
  EXPECT_GT(after.heldout.iou, before.heldout.iou + kMargin);
  EXPECT_GT(last_iou, first_iou + kMargin);
}

// Renderer-labelled training of one class-agnostic policy: all six LM-O objects share every batch
// (one mesh table), the policy imitates the mask-search teacher for a few iterations, and the
// greedy policy must beat the no-op policy on the held-out frames of every object together.
// Registered as its own ctest entry (test_train_learns_objects, without validation layers).
TEST_F(TrainerTest, ClassAgnosticImitationBeatsTheNoOpPolicyOnHeldOutPoses) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset lmo = BopDataset::open({.root = testing::lmo_dir(), .min_visib_fract = 0.5});
  ASSERT_EQ(lmo.objects().size(), 6u);
  TrainConfig c;
  c.run.iterations = 8;
  c.run.threads = 1;  // as above: one core each
  c.run.eval_episodes = 8;  // per object: 48 held-out episodes
  c.imitation = {.iterations = 8, .teacher_start = 0.5, .teacher_end = 0.0, .teacher_iterations = 5,
                 .epochs = 8};
  testing::ScratchDir dir("posefree_learns_objects");
  Trainer trainer(ctx(), lmo, c, dir.path());
  IterationMetrics before;
  trainer.evaluate(before);
  IterationMetrics last;
  for (int i = 0; i < c.run.iterations; ++i) last = trainer.iterate();
  IterationMetrics after;
  trainer.evaluate(after);
  std::printf("held-out final IoU: no-op %.3f, untrained %.3f, trained %.3f (%zu objects); agreement %.2f / %.2f\n",
              after.heldout.iou_initial, before.heldout.iou, after.heldout.iou, after.heldout_objects.size(),
              last.agreement_rotation, last.agreement_translation);
  EXPECT_EQ(last.phase, "imitation");
  EXPECT_EQ(after.heldout_objects.size(), 6u);  // every object was evaluated
  EXPECT_EQ(after.heldout.n, 48);
  const double kMargin = 0.05;  // IoU
  EXPECT_GT(after.heldout.iou, after.heldout.iou_initial + kMargin);
  EXPECT_GT(after.heldout.iou, before.heldout.iou + kMargin);
}

}  // namespace
}  // namespace posefree
