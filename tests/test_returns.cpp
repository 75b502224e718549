// GAE and V-trace (train/returns.h) against values computed by hand in the comments.
#include "train/returns.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace posefree::rl {
namespace {

constexpr float kTol = 1e-5f;

// A single-env or time-major rollout with its own storage; flags default to 0 and valid to 1.
struct Rollout {
  int T, B;
  std::vector<float> rewards, values;
  std::vector<uint8_t> terminated, truncated, valid;
  Rollout(int t, int b, std::vector<float> r, std::vector<float> v)
      : T(t), B(b), rewards(std::move(r)), values(std::move(v)),
        terminated(rewards.size(), 0), truncated(rewards.size(), 0), valid(rewards.size(), 1) {}
  RolloutView view() const { return {T, B, rewards, terminated, truncated, valid, values}; }
};

struct GaeOut {
  std::vector<float> adv, ret;
};
GaeOut run_gae(const Rollout& r, float gamma, float lambda) {
  GaeOut o{std::vector<float>(r.rewards.size()), std::vector<float>(r.rewards.size())};
  gae(r.view(), gamma, lambda, o.adv, o.ret);
  return o;
}

void expect_near(const std::vector<float>& actual, const std::vector<float>& expected) {
  ASSERT_EQ(actual.size(), expected.size());
  for (size_t i = 0; i < actual.size(); ++i) EXPECT_NEAR(actual[i], expected[i], kTol) << "at " << i;
}

// gamma 0.9, r = (1, 2, 3), V(s_0..s_3) = (0.5, 1, 1.5, 2), no episode end.
Rollout three_steps() { return Rollout(3, 1, {1, 2, 3}, {0.5f, 1.0f, 1.5f, 2.0f}); }

TEST(Gae, LambdaOneIsDiscountedReturnMinusValue) {
  // G_2 = 3 + 0.9 * 2 = 4.8;  G_1 = 2 + 0.9 * 4.8 = 6.32;  G_0 = 1 + 0.9 * 6.32 = 6.688.
  // A = G - V = (6.688 - 0.5, 6.32 - 1, 4.8 - 1.5) = (6.188, 5.32, 3.3).
  const GaeOut o = run_gae(three_steps(), 0.9f, 1.0f);
  expect_near(o.adv, {6.188f, 5.32f, 3.3f});
  expect_near(o.ret, {6.688f, 6.32f, 4.8f});
}

TEST(Gae, LambdaZeroIsOneStepTdError) {
  // delta_0 = 1 + 0.9 * 1 - 0.5 = 1.4;  delta_1 = 2 + 0.9 * 1.5 - 1 = 2.35;  delta_2 = 3 + 1.8 - 1.5 = 3.3.
  const GaeOut o = run_gae(three_steps(), 0.9f, 0.0f);
  expect_near(o.adv, {1.4f, 2.35f, 3.3f});
  expect_near(o.ret, {1.9f, 3.35f, 4.8f});  // A + V
}

TEST(Gae, IntermediateLambda) {
  // gamma * lambda = 0.45:  A_2 = 3.3;  A_1 = 2.35 + 0.45 * 3.3 = 3.835;  A_0 = 1.4 + 0.45 * 3.835 = 3.12575.
  const GaeOut o = run_gae(three_steps(), 0.9f, 0.5f);
  expect_near(o.adv, {3.12575f, 3.835f, 3.3f});
}

// r = (1, 2, 3), V = (0.5, 1, 9, 2), episode ends at step 1 (s_2 is its final observation, V 9).
Rollout ends_at_step_one(bool terminated) {
  Rollout r(3, 1, {1, 2, 3}, {0.5f, 1.0f, 9.0f, 2.0f});
  (terminated ? r.terminated : r.truncated)[1] = 1;
  return r;
}

TEST(Gae, TerminationCutsAndDoesNotBootstrap) {
  // A_2 = 3 + 0.9 * 2 - 9 = -4.2.  A_1 = 2 + 0 - 1 = 1 (no V(s_2), no A_2).
  // A_0 = (1 + 0.9 * 1 - 0.5) + 0.9 * 1 = 1.4 + 0.9 = 2.3; return 2.8 = 1 + 0.9 * 2.
  const GaeOut o = run_gae(ends_at_step_one(true), 0.9f, 1.0f);
  expect_near(o.adv, {2.3f, 1.0f, -4.2f});
  expect_near(o.ret, {2.8f, 2.0f, 4.8f});
}

TEST(Gae, TruncationBootstrapsButCuts) {
  // A_1 = 2 + 0.9 * 9 - 1 = 9.1 (bootstraps V(s_2) = 9, no A_2); return 10.1.
  // A_0 = 1.4 + 0.9 * 9.1 = 9.59; return 10.09 = 1 + 0.9 * 10.1.  A_2 = -4.2 as before.
  const GaeOut o = run_gae(ends_at_step_one(false), 0.9f, 1.0f);
  expect_near(o.adv, {9.59f, 9.1f, -4.2f});
  expect_near(o.ret, {10.09f, 10.1f, 4.8f});
}

TEST(Gae, ResetStepAfterDoneGetsNoSignal) {
  // Next-step autoreset: step 1 terminates, step 2 is the reset step (valid 0; its stored reward 5
  // is ignored), step 3 belongs to the new episode. V = (0.5, 1, 9, 4, 2).
  // A_3 = 3 + 0.9 * 2 - 4 = 0.8, return 4.8.  A_2 = 0, return V(s_2) = 9.
  // A_1 = 2 - 1 = 1, return 2.  A_0 = 1.4 + 0.9 * 1 = 2.3, return 2.8.
  Rollout r(4, 1, {1, 2, 5, 3}, {0.5f, 1.0f, 9.0f, 4.0f, 2.0f});
  r.terminated[1] = 1;
  r.valid[2] = 0;
  const GaeOut o = run_gae(r, 0.9f, 1.0f);
  expect_near(o.adv, {2.3f, 1.0f, 0.0f, 0.8f});
  expect_near(o.ret, {2.8f, 2.0f, 9.0f, 4.8f});
}

TEST(Gae, TwoEnvironmentsInterleaveTimeMajor) {
  // gamma 0.5, lambda 1, T = 2, B = 2; index t * 2 + b.
  // env 0: r = (1, 1), V = (0, 0, 4):  A_1 = 1 + 0.5 * 4 - 0 = 3;  A_0 = 1 + 0 - 0 + 0.5 * 3 = 2.5.
  // env 1: step 0 is a reset step (the previous rollout ended with a done step), step 1 has r 2
  //   and terminates, V = (1, 3, 8):  A_0 = 0, return 1;  A_1 = 2 - 3 = -1, return 2.
  Rollout r(2, 2, {1, 0, 1, 2}, {0, 1, 0, 3, 4, 8});
  r.valid[1] = 0;       // (t 0, env 1)
  r.terminated[3] = 1;  // (t 1, env 1)
  const GaeOut o = run_gae(r, 0.5f, 1.0f);
  expect_near(o.adv, {2.5f, 0.0f, 3.0f, -1.0f});
  expect_near(o.ret, {2.5f, 1.0f, 3.0f, 2.0f});
}

TEST(Gae, BadArgumentsThrow) {
  Rollout r = three_steps();
  std::vector<float> a(3), ret(3), short_out(2);
  EXPECT_THROW(gae(r.view(), 1.5f, 0.9f, a, ret), std::invalid_argument);   // gamma > 1
  EXPECT_THROW(gae(r.view(), 0.9f, -0.1f, a, ret), std::invalid_argument);  // lambda < 0
  EXPECT_THROW(gae(r.view(), 0.9f, 0.9f, short_out, ret), std::invalid_argument);
  r.values.pop_back();  // T values instead of T + 1
  EXPECT_THROW(gae(r.view(), 0.9f, 0.9f, a, ret), std::invalid_argument);
}

// --- V-trace ---

struct Segment {
  std::vector<float> rewards, values, log_rhos;
  std::vector<uint8_t> terminated, truncated, valid;
  Segment(std::vector<float> r, std::vector<float> v, std::vector<float> lr = {})
      : rewards(std::move(r)), values(std::move(v)), log_rhos(std::move(lr)),
        terminated(rewards.size(), 0), truncated(rewards.size(), 0), valid(rewards.size(), 1) {
    if (log_rhos.empty()) log_rhos.assign(rewards.size(), 0.0f);  // on-policy
  }
  VtraceSegment view() const { return {rewards, terminated, truncated, valid, values, log_rhos}; }
};

VtraceResult run_vtrace(const Segment& s, float gamma, float rho_bar = 1, float c_bar = 1) {
  return vtrace(s.view(), VtraceParams{gamma, rho_bar, c_bar});
}

TEST(Vtrace, OnPolicyIsTheNStepReturn) {
  // r = (1, 2, 3), V = (0.5, 1, 1.5, 2), gamma 0.9, rho = c = 1:
  // v_0 = 1 + 0.9 * 2 + 0.81 * 3 + 0.729 * 2 = 1 + 1.8 + 2.43 + 1.458 = 6.688;
  // v_1 = 2 + 0.9 * 3 + 0.81 * 2 = 6.32;  v_2 = 3 + 0.9 * 2 = 4.8.
  const VtraceResult v = run_vtrace(Segment({1, 2, 3}, {0.5f, 1.0f, 1.5f, 2.0f}), 0.9f);
  expect_near(v.targets, {6.688f, 6.32f, 4.8f});
  expect_near(v.rhos, {1, 1, 1});
  expect_near(v.cs, {1, 1, 1});
}

TEST(Vtrace, RatiosAreClipped) {
  // One step, r 1, V = (0.5, 2), gamma 0.9: TD error 1 + 1.8 - 0.5 = 2.3.
  const Segment big({1}, {0.5f, 2.0f}, {std::log(3.0f)});
  const VtraceResult a = run_vtrace(big, 0.9f);  // ratio 3, rho_bar = c_bar = 1
  EXPECT_NEAR(a.rhos[0], 1.0f, kTol);
  EXPECT_NEAR(a.cs[0], 1.0f, kTol);
  EXPECT_NEAR(a.targets[0], 0.5f + 2.3f, kTol);  // 2.8
  const VtraceResult b = run_vtrace(Segment({1}, {0.5f, 2.0f}, {std::log(0.5f)}), 0.9f);
  EXPECT_NEAR(b.rhos[0], 0.5f, kTol);
  EXPECT_NEAR(b.cs[0], 0.5f, kTol);
  EXPECT_NEAR(b.targets[0], 0.5f + 0.5f * 2.3f, kTol);  // 1.65
}

TEST(Vtrace, RhoAndCUseTheirOwnClips) {
  // rho_bar 2, c_bar 1, ratio 3 at both steps: rho = 2, c = 1. r = (1, 2), V = (0.5, 1, 2), gamma 0.9.
  // delta_1 = 2 * (2 + 0.9 * 2 - 1) = 5.6, v_1 = 1 + 5.6 = 6.6.
  // delta_0 = 2 * (1 + 0.9 * 1 - 0.5) = 2.8, v_0 = 0.5 + 2.8 + 0.9 * 1 * 5.6 = 8.34.
  const float l3 = std::log(3.0f);
  const VtraceResult v = run_vtrace(Segment({1, 2}, {0.5f, 1.0f, 2.0f}, {l3, l3}), 0.9f, 2, 1);
  expect_near(v.rhos, {2, 2});
  expect_near(v.cs, {1, 1});
  expect_near(v.targets, {8.34f, 6.6f});
  // Ratio 0.5 then 3: rho_0 = c_0 = 0.5; delta_0 = 0.5 * 1.4 = 0.7; the trace uses c_0:
  // v_0 = 0.5 + 0.7 + 0.9 * 0.5 * 5.6 = 3.72.
  const VtraceResult w =
      run_vtrace(Segment({1, 2}, {0.5f, 1.0f, 2.0f}, {std::log(0.5f), l3}), 0.9f, 2, 1);
  expect_near(w.targets, {3.72f, 6.6f});
  expect_near(w.cs, {0.5f, 1.0f});
}

TEST(Vtrace, TerminationAndTruncationEndTheTrace) {
  // r = (1, 2, 3), V = (0.5, 1, 9, 2), gamma 0.9, on-policy; the episode ends at step 1.
  // Terminated: v_1 = 2 (no V(s_2)), v_0 = 0.5 + 1.4 + 0.9 * (2 - 1) = 2.8, v_2 = 3 + 1.8 = 4.8.
  Segment s({1, 2, 3}, {0.5f, 1.0f, 9.0f, 2.0f});
  s.terminated[1] = 1;
  expect_near(run_vtrace(s, 0.9f).targets, {2.8f, 2.0f, 4.8f});
  // Truncated: v_1 = 2 + 0.9 * 9 = 10.1, v_0 = 1 + 0.9 * 10.1 = 10.09; v_2 still 4.8 (not continued).
  s.terminated[1] = 0;
  s.truncated[1] = 1;
  expect_near(run_vtrace(s, 0.9f).targets, {10.09f, 10.1f, 4.8f});
}

TEST(Vtrace, InvalidStepsGetTheirValueAndNoTrace) {
  // Step 1 terminates, step 2 is the reset step (reward 5 and ratio 3 ignored), V = (0.5, 1, 9, 4, 2).
  // v_3 = 3 + 0.9 * 2 = 4.8;  v_2 = V(s_2) = 9, rho = c = 0;  v_1 = 2;  v_0 = 2.8.
  Segment s({1, 2, 5, 3}, {0.5f, 1.0f, 9.0f, 4.0f, 2.0f}, {0, 0, std::log(3.0f), 0});
  s.terminated[1] = 1;
  s.valid[2] = 0;
  const VtraceResult v = run_vtrace(s, 0.9f);
  expect_near(v.targets, {2.8f, 2.0f, 9.0f, 4.8f});
  expect_near(v.rhos, {1, 1, 0, 1});
  expect_near(v.cs, {1, 1, 0, 1});
  // An invalid first step of the segment (the previous one ended) with a NaN ratio is fine too.
  Segment first({0, 1}, {3.0f, 0.5f, 2.0f}, {std::nanf(""), 0});
  first.valid[0] = 0;
  // v_0 = V(s_0) = 3;  v_1 = 0.5 + (1 + 0.9 * 2 - 0.5) = 2.8.
  expect_near(run_vtrace(first, 0.9f).targets, {3.0f, 2.8f});
}

TEST(Vtrace, BadArgumentsThrow) {
  const Segment s({1, 2}, {0.5f, 1.0f, 2.0f});
  EXPECT_THROW(run_vtrace(s, 0.9f, 0.5f, 1.0f), std::invalid_argument);  // rho_bar < c_bar
  EXPECT_THROW(run_vtrace(s, 0.9f, 1.0f, 0.0f), std::invalid_argument);  // c_bar not > 0
  EXPECT_THROW(run_vtrace(s, 1.1f), std::invalid_argument);              // gamma > 1
  Segment short_values = s;
  short_values.values.pop_back();  // n values instead of n + 1
  EXPECT_THROW(run_vtrace(short_values, 0.9f), std::invalid_argument);
  Segment short_ratios = s;
  short_ratios.log_rhos.pop_back();
  EXPECT_THROW(run_vtrace(short_ratios, 0.9f), std::invalid_argument);
  Segment nan_ratio = s;
  nan_ratio.log_rhos[0] = std::nanf("");
  EXPECT_THROW(run_vtrace(nan_ratio, 0.9f), std::invalid_argument);
}

}  // namespace
}  // namespace posefree::rl
