#include "train/trainer.h"

#include <chrono>
#include <fstream>
#include <map>
#include <random>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/lod_fidelity.h"
#include "envs/batch_env.h"
#include "envs/bop_results.h"
#include "envs/evaluation.h"
#include "envs/pose_metrics.h"
#include "train/losses.h"
#include "train/policy.h"
#include "train/replay.h"
#include "train/returns.h"

namespace posefree {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }


torch::Tensor state_tensor(const BatchEnv& env) {
  const auto& o = env.config().observation;
  // The environment's own buffer, wrapped: inference reads it in place.
  return torch::from_blob(const_cast<uint8_t*>(env.observations().data()),
                          {env.num_envs(), o.height, o.width, kStateChannels}, torch::kUInt8);
}

// Environment actions of one row of sampled action tensors.
void to_env_actions(const torch::Tensor& actions, bool discrete, std::vector<DiscreteAction>& d,
                    std::vector<ContinuousAction>& c) {
  const auto a = actions.contiguous();
  const int n = int(a.size(0));
  if (discrete) {
    const int64_t* p = a.data_ptr<int64_t>();
    d.resize(n);
    for (int i = 0; i < n; ++i) d[i] = {int(p[2 * i]), int(p[2 * i + 1])};
  } else {
    const float* p = a.data_ptr<float>();
    c.resize(n);
    for (int i = 0; i < n; ++i) c[i] = continuous_action(p + 7 * i);
  }
}

// One rollout's data, time-major [T][B] (observations [T + 1][B]).
struct Rollout {
  torch::Tensor states, actions, log_probs;
  std::vector<float> rewards, values, advantages, returns;
  std::vector<uint8_t> terminated, truncated, valid;
  // With ppo.head_baselines: the rotation head's share of log_probs, and what each op alone
  // would have paid (BatchEnv::single_op_rewards()).
  torch::Tensor rotation_log_probs;
  std::vector<float> rotation_only, translation_only;
};

// The greedy policy over fixed starts: final poses and IoUs (initial and final).
struct GreedyRun {
  std::vector<Pose> final_pose;
  std::vector<double> iou_initial, iou_final;
  std::vector<std::vector<Pose>> trajectory;
};

GreedyRun run_greedy(vulkan::Context& ctx, const BopDataset& dataset, const Mesh& mesh,
                     const TrainConfig& config, PolicyNet& net, std::span<const EpisodeStart> starts,
                     int steps, BoxSource box, const std::function<void(int, int)>& progress) {
  GreedyRun run;
  const size_t n = starts.size();
  run.final_pose.resize(n);
  run.iou_initial.resize(n);
  run.iou_final.resize(n);
  run.trajectory.resize(n);
  if (n == 0) return run;
  std::map<const BopAnnotation*, std::vector<size_t>> index_of;
  for (size_t i = 0; i < n; ++i) index_of[starts[i].annotation].push_back(i);
  EnvConfig env_config = config.env;
  env_config.num_envs = int(std::min<size_t>(n, 64));
  env_config.max_steps = steps;
  env_config.box = box;
  BatchEnv env(ctx, dataset, mesh, EpisodeSource::fixed({starts.begin(), starts.end()}), env_config);
  env.reset();
  torch::Generator generator = at::detail::createCPUGenerator(0);
  std::vector<int> slot_start(env.num_envs(), -1);
  std::map<const BopAnnotation*, size_t> used;
  auto bind = [&](int i) {  // which start the episode in slot i is
    const auto& list = index_of.at(env.start(i).annotation);
    slot_start[i] = int(list[used[env.start(i).annotation]++]);
    run.iou_initial[slot_start[i]] = env.infos()[i].iou;
    run.trajectory[slot_start[i]].push_back(env.pose(i));
  };
  for (int i = 0; i < env.num_envs(); ++i)
    if (env.infos()[i].active) bind(i);
  size_t finished = 0;
  std::vector<DiscreteAction> d;
  std::vector<ContinuousAction> c;
  int step_calls = 0;
  while (finished < n) {
    {
      torch::NoGradGuard no_grad;
      const auto out = net->forward(state_tensor(env));
      to_env_actions(sample_actions(out, net->log_std, config.network.discrete, true, generator).actions,
                     config.network.discrete, d, c);
    }
    if (config.network.discrete) env.step(d);
    else env.step(c);
    ++step_calls;
    for (int i = 0; i < env.num_envs(); ++i) {
      const StepInfo& info = env.infos()[i];
      if (!info.active) continue;
      if (info.reset) {
        bind(i);
        continue;
      }
      const int s = slot_start[i];
      run.trajectory[s].push_back(env.pose(i));
      if (env.terminated()[i] || env.truncated()[i]) {
        run.final_pose[s] = env.pose(i);
        run.iou_final[s] = info.iou;
        while (int(run.trajectory[s].size()) <= steps) run.trajectory[s].push_back(env.pose(i));
        ++finished;
        if (progress) progress(int(finished), int(n));
      }
    }
    if (step_calls > (steps + 2) * int(n)) throw std::logic_error("policy refinement did not finish");
  }
  return run;
}

}  // namespace

struct Trainer::Impl {
  vulkan::Context& ctx;
  const BopDataset& dataset;
  TrainConfig config;
  std::filesystem::path run_dir;
  Mesh mesh;
  std::vector<const BopAnnotation*> train_set, test_set;
  std::unique_ptr<BatchEnv> env;
  PolicyNet net{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer;
  torch::Generator generator = at::detail::createCPUGenerator(0);
  rl::PriorityReplay replay;
  std::vector<Rollout> stored;  // replay rollouts, ring
  int iteration = 0;
  int64_t samples = 0;
  Timings timings;
  std::unique_ptr<ModelPoints> model;

  Impl(vulkan::Context& c, const BopDataset& d, const TrainConfig& cfg, std::filesystem::path dir)
      : ctx(c), dataset(d), config(cfg), run_dir(std::move(dir)),
        replay(size_t(cfg.vtrace.replay_rollouts) * cfg.env.num_envs *
                   (cfg.ppo.rollout_steps - cfg.vtrace.n_steps + 1),
               cfg.vtrace.priority_alpha, 1e-3, mix_seed(cfg.run.seed, 7)) {}

  int segments_per_rollout() const {
    return config.env.num_envs * (config.ppo.rollout_steps - config.vtrace.n_steps + 1);
  }
  PolicyOutput forward(const torch::Tensor& states) { return net->forward(states); }
  IterationMetrics iterate();
  void rollout(Rollout& r, IterationMetrics& m);
  void ppo_update(Rollout& r, IterationMetrics& m, int& updates);
  void vtrace_update(int count, IterationMetrics& m);
  void evaluate(IterationMetrics& m);
};

void Trainer::Impl::rollout(Rollout& r, IterationMetrics& m) {
  const int T = config.ppo.rollout_steps, B = config.env.num_envs;
  const auto& o = config.env.observation;
  const bool discrete = config.network.discrete;
  r.states = torch::empty({T + 1, B, o.height, o.width, kStateChannels}, torch::kUInt8);
  r.actions = discrete ? torch::empty({T, B, 2}, torch::kInt64) : torch::empty({T, B, 7});
  r.log_probs = torch::empty({T, B});
  r.rewards.assign(size_t(T) * B, 0.f);
  const bool head_baselines = config.ppo.head_baselines;
  if (head_baselines) {
    r.rotation_log_probs = torch::empty({T, B});
    r.rotation_only.assign(size_t(T) * B, 0.f);
    r.translation_only.assign(size_t(T) * B, 0.f);
  }
  r.values.assign(size_t(T + 1) * B, 0.f);
  r.terminated.assign(size_t(T) * B, 0);
  r.truncated.assign(size_t(T) * B, 0);
  r.valid.assign(size_t(T) * B, 0);

  auto t0 = Clock::now();
  env->reset(mix_seed(config.run.seed, uint64_t(iteration)));
  generator.set_current_seed(mix_seed(config.run.seed + 1, uint64_t(iteration)));
  timings.env += since(t0);
  std::vector<double> returns(B, 0.0);
  std::vector<DiscreteAction> d;
  std::vector<ContinuousAction> c;
  double iou_sum = 0, rot = 0, proj = 0;
  int iou_n = 0;
  for (int t = 0; t <= T; ++t) {
    t0 = Clock::now();
    const torch::Tensor states = state_tensor(*env);
    r.states[t].copy_(states);  // the one copy: the environment reuses its buffer
    torch::Tensor actions;
    {
      torch::NoGradGuard no_grad;
      const PolicyOutput out = forward(states);
      std::copy_n(out.value.contiguous().data_ptr<float>(), B, r.values.begin() + size_t(t) * B);
      if (t < T) {
        const ActionSample s = sample_actions(out, net->log_std, discrete, false, generator);
        r.actions[t].copy_(s.actions);
        r.log_probs[t].copy_(s.log_prob);
        if (head_baselines) r.rotation_log_probs[t].copy_(categorical_log_prob(out.rotation, s.actions.select(1, 0)));
        actions = s.actions;
      }
    }
    timings.inference += since(t0);
    if (t == T) break;
    t0 = Clock::now();
    to_env_actions(actions, discrete, d, c);
    if (discrete) env->step(d);
    else env->step(c);
    timings.env += since(t0);
    for (int b = 0; b < B; ++b) {
      const size_t k = size_t(t) * B + b;
      const StepInfo& info = env->infos()[b];
      r.valid[k] = !info.reset;
      r.rewards[k] = env->rewards()[b];
      r.terminated[k] = env->terminated()[b];
      r.truncated[k] = env->truncated()[b];
      if (!r.valid[k]) continue;
      if (head_baselines) {
        r.rotation_only[k] = env->single_op_rewards()[b].rotation_only;
        r.translation_only[k] = env->single_op_rewards()[b].translation_only;
      }
      ++samples;
      ++timings.rollout_samples;
      returns[b] += r.rewards[k];
      iou_sum += info.iou;
      ++iou_n;
      if (r.terminated[k] || r.truncated[k]) {
        ++m.episodes;
        m.episode_return += returns[b];
        m.final_iou += info.iou;
        m.goal_rate += r.terminated[k];
        const BopAnnotation& a = *env->start(b).annotation;  // ground truth: logged, never a loss
        rot += rotation_error_deg(env->pose(b).R, a.pose.R);
        proj += proj2d_error(model->points(), env->pose(b), a.pose, dataset.image_of(a).K);
        returns[b] = 0;
      }
    }
  }
  if (m.episodes > 0) {
    m.episode_return /= m.episodes, m.final_iou /= m.episodes, m.goal_rate /= m.episodes;
    m.final_rotation_deg = rot / m.episodes, m.final_proj2d_px = proj / m.episodes;
  }
  m.mean_iou = iou_n ? iou_sum / iou_n : 0;
  r.advantages.assign(size_t(T) * B, 0.f);
  r.returns.assign(size_t(T) * B, 0.f);
  rl::gae({T, B, r.rewards, r.terminated, r.truncated, r.valid, r.values}, float(config.ppo.gamma),
          float(config.ppo.gae_lambda), r.advantages, r.returns);
}

void Trainer::Impl::ppo_update(Rollout& r, IterationMetrics& m, int& updates) {
  const int T = config.ppo.rollout_steps, B = config.env.num_envs;
  std::vector<int64_t> valid;
  for (int64_t k = 0; k < int64_t(T) * B; ++k)
    if (r.valid[k]) valid.push_back(k);
  if (valid.empty()) return;
  const auto& o = config.env.observation;
  const auto states = r.states.narrow(0, 0, T).reshape({int64_t(T) * B, o.height, o.width, kStateChannels});
  const auto actions = r.actions.reshape({int64_t(T) * B, -1});
  const auto old_log_probs = r.log_probs.reshape({-1});
  const auto advantages = torch::from_blob(r.advantages.data(), {int64_t(T) * B});
  const auto returns = torch::from_blob(r.returns.data(), {int64_t(T) * B});
  torch::Tensor old_rotation_log_probs, rotation_only, translation_only;
  if (config.ppo.head_baselines) {
    old_rotation_log_probs = r.rotation_log_probs.reshape({-1});
    rotation_only = torch::from_blob(r.rotation_only.data(), {int64_t(T) * B});
    translation_only = torch::from_blob(r.translation_only.data(), {int64_t(T) * B});
  }
  const auto valid_index = torch::tensor(valid, torch::kInt64);
  const auto normalized = [&](const torch::Tensor& adv) {
    return config.ppo.normalize_advantages ? normalize_advantages(adv) : adv;
  };
  const auto t0 = Clock::now();
  bool stop = false;
  for (int epoch = 0; epoch < config.ppo.epochs && !stop; ++epoch) {
    const auto order = valid_index.index_select(0, torch::randperm(int64_t(valid.size()), generator));
    for (int64_t first = 0; first < order.size(0); first += config.ppo.batch) {
      const auto idx = order.narrow(0, first, std::min<int64_t>(config.ppo.batch, order.size(0) - first));
      const PolicyOutput out = forward(states.index_select(0, idx));
      const auto adv = advantages.index_select(0, idx);
      const auto a = actions.index_select(0, idx);
      const auto old_lp = old_log_probs.index_select(0, idx);
      std::vector<Surrogate> surrogates;
      if (config.ppo.head_baselines) {
        // Each head's baseline is what the step would have paid had that head taken the no-op.
        const auto old_rotation = old_rotation_log_probs.index_select(0, idx);
        surrogates.push_back({categorical_log_prob(out.rotation, a.select(1, 0)), old_rotation,
                              normalized(adv - translation_only.index_select(0, idx))});
        surrogates.push_back({categorical_log_prob(out.translation, a.select(1, 1)), old_lp - old_rotation,
                              normalized(adv - rotation_only.index_select(0, idx))});
      } else {
        surrogates.push_back({log_prob(out, net->log_std, config.network.discrete, a), old_lp, normalized(adv)});
      }
      const PpoLoss loss = ppo_loss(surrogates, out.value, returns.index_select(0, idx),
                                    entropy(out, net->log_std, config.network.discrete), config.ppo.clip,
                                    config.ppo.value_coef, config.ppo.entropy_coef);
      // The KL is measured before this minibatch's step: the policy has moved far enough.
      if (config.ppo.target_kl > 0 && loss.approx_kl > 1.5 * config.ppo.target_kl) {
        stop = true;
        break;
      }
      optimizer->zero_grad();
      loss.total.backward();
      torch::nn::utils::clip_grad_norm_(net->parameters(), config.ppo.max_grad_norm);
      optimizer->step();
      ++updates;
      m.policy_loss += loss.policy.item<double>();
      m.value_loss += loss.value.item<double>();
      m.entropy += loss.entropy.item<double>();
      m.approx_kl += loss.approx_kl;
      m.clip_fraction += loss.clip_fraction;
      timings.update_samples += idx.size(0);
    }
  }
  timings.ppo += since(t0);
  m.ppo_updates = updates;
  if (updates > 0) {
    m.policy_loss /= updates, m.value_loss /= updates, m.entropy /= updates;
    m.approx_kl /= updates, m.clip_fraction /= updates;
  }
}

void Trainer::Impl::vtrace_update(int count, IterationMetrics& m) {
  const int T = config.ppo.rollout_steps, B = config.env.num_envs, n = config.vtrace.n_steps;
  const int per = segments_per_rollout(), starts_per_env = T - n + 1;
  const auto& o = config.env.observation;
  const rl::VtraceParams params{float(config.ppo.gamma), float(config.vtrace.rho_bar), float(config.vtrace.c_bar)};
  const auto t0 = Clock::now();
  double rho_sum = 0, rho_clipped = 0, target_sum = 0, loss_sum = 0;
  int64_t positions = 0;
  for (int u = 0; u < count; ++u) {
    const auto slots = replay.sample(size_t(config.vtrace.batch));
    const int64_t S = int64_t(slots.size());
    // Gather each segment's n + 1 states, n actions and behaviour log-probabilities.
    auto states = torch::empty({S, n + 1, o.height, o.width, kStateChannels}, torch::kUInt8);
    auto actions = torch::empty({S, n, config.network.discrete ? 2 : 7},
                                config.network.discrete ? torch::kInt64 : torch::kFloat32);
    auto behaviour = torch::empty({S, n});
    struct Where { int rollout, b, t; };
    std::vector<Where> where(S);
    for (int64_t s = 0; s < S; ++s) {
      const int rollout = int(slots[s] / per), k = int(slots[s] % per);
      where[s] = {rollout, k / starts_per_env, k % starts_per_env};
      const Rollout& r = stored[rollout];
      const Where& w = where[s];
      states[s].copy_(r.states.narrow(0, w.t, n + 1).select(1, w.b));
      actions[s].copy_(r.actions.narrow(0, w.t, n).select(1, w.b));
      behaviour[s].copy_(r.log_probs.narrow(0, w.t, n).select(1, w.b));
    }
    const PolicyOutput out = forward(states.reshape({S * (n + 1), o.height, o.width, kStateChannels}));
    const auto values = out.value.reshape({S, n + 1});
    torch::Tensor current;
    {
      torch::NoGradGuard no_grad;
      PolicyOutput first{out.rotation.reshape({S, n + 1, -1}).narrow(1, 0, n).reshape({S * n, -1}),
                         out.translation.reshape({S, n + 1, -1}).narrow(1, 0, n).reshape({S * n, -1}),
                         values.narrow(1, 0, n).reshape({-1})};
      current = log_prob(first, net->log_std, config.network.discrete, actions.reshape({S * n, -1})).reshape({S, n});
    }
    const auto log_rhos = (current - behaviour).contiguous();
    const auto v = values.detach().contiguous();
    std::vector<float> targets(size_t(S) * n), mask(size_t(S) * n, 0.f);
    std::vector<double> priorities(S);
    for (int64_t s = 0; s < S; ++s) {
      const Rollout& r = stored[where[s].rollout];
      std::vector<float> rew(n);
      std::vector<uint8_t> term(n), trunc(n), val(n);
      for (int q = 0; q < n; ++q) {
        const size_t k = size_t(where[s].t + q) * B + where[s].b;
        rew[q] = r.rewards[k], term[q] = r.terminated[k], trunc[q] = r.truncated[k], val[q] = r.valid[k];
      }
      const auto res = rl::vtrace({rew, term, trunc, val, {v.data_ptr<float>() + s * (n + 1), size_t(n + 1)},
                                   {log_rhos.data_ptr<float>() + s * n, size_t(n)}}, params);
      double err = 0;
      int count_valid = 0;
      for (int q = 0; q < n; ++q) {
        targets[s * n + q] = res.targets[q];
        if (!val[q]) continue;
        mask[s * n + q] = 1.f;
        err += std::abs(res.targets[q] - v.data_ptr<float>()[s * (n + 1) + q]);
        ++count_valid;
        rho_sum += res.rhos[q];
        rho_clipped += std::exp(log_rhos.data_ptr<float>()[s * n + q]) > config.vtrace.rho_bar;
        target_sum += res.targets[q];
        ++positions;
      }
      priorities[s] = count_valid ? err / count_valid : 0.0;
    }
    const auto mask_t = torch::from_blob(mask.data(), {S, n});
    const auto target_t = torch::from_blob(targets.data(), {S, n});
    const auto keep = mask_t.reshape({-1}).nonzero().squeeze(1);
    if (keep.numel() == 0) continue;
    const auto loss = vtrace_value_loss(values.narrow(1, 0, n).reshape({-1}).index_select(0, keep),
                                        target_t.reshape({-1}).index_select(0, keep), config.ppo.value_coef);
    optimizer->zero_grad();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(net->parameters(), config.ppo.max_grad_norm);
    optimizer->step();
    replay.update(slots, priorities);
    loss_sum += loss.item<double>();
    ++m.vtrace_updates;
  }
  timings.vtrace += since(t0);
  if (m.vtrace_updates) m.vtrace_value_loss = loss_sum / m.vtrace_updates;
  if (positions) {
    m.vtrace_rho = rho_sum / positions;
    m.vtrace_rho_clipped = rho_clipped / positions;
    m.vtrace_target = target_sum / positions;
  }
}

IterationMetrics Trainer::Impl::iterate() {
  IterationMetrics m;
  m.iteration = iteration + 1;
  const auto t0 = Clock::now();
  const int64_t before = samples;
  Rollout r;
  rollout(r, m);
  m.rollout_s = since(t0);
  const auto t1 = Clock::now();
  int updates = 0;
  ppo_update(r, m, updates);
  // Into the replay: segments of n steps starting at every t, for every environment.
  const int T = config.ppo.rollout_steps, B = config.env.num_envs, n = config.vtrace.n_steps;
  std::vector<double> priorities;
  for (int b = 0; b < B; ++b)
    for (int t = 0; t + n <= T; ++t) {
      double sum = 0;
      int count = 0;
      for (int q = 0; q < n; ++q) {
        const size_t k = size_t(t + q) * B + b;
        if (r.valid[k]) sum += std::abs(r.advantages[k]), ++count;
      }
      priorities.push_back(count ? sum / count : 0.0);
    }
  const auto slots = replay.add(priorities);
  const size_t ring = slots.front() / size_t(segments_per_rollout());
  if (stored.size() <= ring) stored.resize(ring + 1);
  stored[ring] = std::move(r);
  if (config.vtrace.on_off_ratio > 0 && updates > 0)
    vtrace_update(std::max(1, updates / config.vtrace.on_off_ratio), m);
  m.update_s = since(t1);
  ++iteration;
  m.samples = samples;
  m.samples_per_s = double(samples - before) / (m.rollout_s + m.update_s);
  if (config.run.eval_every > 0 && iteration % config.run.eval_every == 0) evaluate(m);
  return m;
}

void Trainer::Impl::evaluate(IterationMetrics& m) {
  const auto starts = noisy_starts(std::span(test_set).first(std::min<size_t>(test_set.size(), config.run.eval_episodes)),
                                   config.noise, mix_seed(config.run.seed, 99));
  if (starts.empty()) return;
  const GreedyRun run = run_greedy(ctx, dataset, mesh, config, net, starts, config.run.eval_steps,
                                  config.run.eval_box, {});
  // The same metrics as posefree eval (envs/evaluation.h), LINEMOD's symmetric objects by ADD-S.
  const auto symmetric = linemod_symmetric_objects();
  const EvalConfig eval{.symmetric = {symmetric.begin(), symmetric.end()}};
  std::vector<EpisodeStart> refined(starts.begin(), starts.end());
  double iou = 0, iou0 = 0;
  for (size_t i = 0; i < starts.size(); ++i) {
    refined[i].initial = run.final_pose[i];
    iou += run.iou_final[i];
    iou0 += run.iou_initial[i];
  }
  // Both pose sets as BOP results, for posefree eval's full tables (score = IoU in the reward frame).
  std::vector<BopResult> initial_csv, refined_csv;
  for (size_t i = 0; i < starts.size(); ++i) {
    const BopAnnotation& a = *starts[i].annotation;
    initial_csv.push_back({a.scene_id, a.im_id, a.obj_id, run.iou_initial[i], starts[i].initial});
    refined_csv.push_back({a.scene_id, a.im_id, a.obj_id, run.iou_final[i], run.final_pose[i]});
  }
  std::filesystem::create_directories(run_dir);
  write_bop_results(run_dir / "heldout_initial.csv", initial_csv);
  write_bop_results(run_dir / "heldout_refined.csv", refined_csv);
  const Accuracy after = summarize(evaluate_estimates(dataset, refined, eval), eval);
  const Accuracy before = summarize(evaluate_estimates(dataset, starts, eval), eval);
  const double n = double(starts.size());
  m.evaluated = true;
  m.heldout_iou = iou / n, m.heldout_iou_initial = iou0 / n;
  m.heldout_add_01d = after.add[2], m.heldout_add_01d_initial = before.add[2];
  m.heldout_proj2d_5px = after.proj2d[1], m.heldout_proj2d_5px_initial = before.proj2d[1];
}

Trainer::Trainer(vulkan::Context& ctx, const BopDataset& dataset, const TrainConfig& config,
                 const std::filesystem::path& run_dir)
    : impl_(std::make_unique<Impl>(ctx, dataset, config, run_dir)) {
  validate(config);
  Impl& s = *impl_;
  torch::set_num_threads(config.run.threads);
  torch::manual_seed(config.run.seed);
  if (dataset.objects().empty()) throw std::invalid_argument("trainer: the dataset has no object with a mesh");
  const int obj_id = config.run.object ? config.run.object : dataset.objects().begin()->first;
  if (!dataset.objects().count(obj_id))
    throw std::invalid_argument(fmt::format("trainer: object {} is not in the dataset", obj_id));
  std::vector<const BopAnnotation*> annotations;
  for (const BopAnnotation* a : dataset.annotations())
    if (a->obj_id == obj_id) annotations.push_back(a);
  const Split split = split_annotations(annotations, config.run.test_fraction, config.run.split_seed);
  s.train_set = split.train;
  s.test_set = split.test;
  if (s.train_set.empty())
    throw std::invalid_argument(fmt::format("trainer: no training annotations of object {}", obj_id));
  const BopObjectInfo& object = dataset.objects().at(obj_id);
  const Mesh full = load_mesh(object.model);
  s.mesh = make_lod(ctx, full, "auto", std::max(config.env.frame.width, config.env.frame.height)).mesh;
  s.model = std::make_unique<ModelPoints>(ModelPoints::of(object));
  EnvConfig env_config = config.env;
  env_config.single_op_rewards = config.ppo.head_baselines;
  s.env = std::make_unique<BatchEnv>(ctx, dataset, s.mesh, EpisodeSource::noisy_ground_truth(s.train_set, config.noise, config.train_noise_min_scale), env_config);
  s.net = PolicyNet(config.network, config.env.observation.width, config.env.observation.height);
  s.optimizer = std::make_unique<torch::optim::Adam>(s.net->parameters(), torch::optim::AdamOptions(config.ppo.lr));
  spdlog::info("training object {} ({} triangles drawn): {} training and {} held-out instances, {} network, "
               "{} environments", obj_id, s.mesh.triangle_count(), s.train_set.size(), s.test_set.size(),
               config.network.backbone, config.env.num_envs);
}

Trainer::~Trainer() = default;

IterationMetrics Trainer::iterate() { return impl_->iterate(); }
void Trainer::evaluate(IterationMetrics& m) { impl_->evaluate(m); }
int Trainer::iteration() const { return impl_->iteration; }
const Trainer::Timings& Trainer::timings() const { return impl_->timings; }

std::vector<float> Trainer::parameters() const {
  std::vector<float> out;
  for (const auto& p : impl_->net->parameters()) {
    const auto c = p.detach().contiguous().reshape({-1});
    out.insert(out.end(), c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  }
  return out;
}

void Trainer::save_checkpoint(const std::filesystem::path& path) const {
  const Impl& s = *impl_;
  torch::serialize::OutputArchive archive, model, optim;
  s.net->save(model);
  s.optimizer->save(optim);
  archive.write("model", model);
  archive.write("optimizer", optim);
  archive.write("iteration", torch::tensor(int64_t(s.iteration)));
  archive.write("samples", torch::tensor(int64_t(s.samples)));
  archive.write("config", c10::IValue(to_toml(s.config)));
  archive.write("replay_rng", c10::IValue(s.replay.state().rng));
  const auto tmp = path.string() + ".tmp";
  archive.save_to(tmp);
  std::filesystem::rename(tmp, path);  // atomic on one file system: old or new, never half
}

void Trainer::load_checkpoint(const std::filesystem::path& path) {
  Impl& s = *impl_;
  torch::serialize::InputArchive archive, model, optim;
  try {
    archive.load_from(path.string());
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + path.string() + " cannot be read: " + e.what_without_backtrace());
  }
  archive.read("model", model);
  archive.read("optimizer", optim);
  s.net->load(model);
  s.optimizer->load(optim);
  torch::Tensor it, samples;
  archive.read("iteration", it);
  archive.read("samples", samples);
  s.iteration = int(it.item<int64_t>());
  s.samples = samples.item<int64_t>();
  c10::IValue rng;
  archive.read("replay_rng", rng);
  auto state = s.replay.state();
  state.rng = rng.toStringRef();
  s.replay.restore(state);
}

void Trainer::train(bool resume, const std::function<void(const IterationMetrics&)>& on_iteration) {
  Impl& s = *impl_;
  std::filesystem::create_directories(s.run_dir);
  const auto checkpoint = s.run_dir / "checkpoint.pt";
  const auto log_path = s.run_dir / "metrics.jsonl";
  if (resume) {
    if (!std::filesystem::exists(checkpoint))
      throw std::invalid_argument("--resume: no checkpoint at " + checkpoint.string());
    load_checkpoint(checkpoint);
    // Keep the log consistent with the checkpoint: drop lines of iterations after it.
    std::vector<std::string> kept;
    std::ifstream in(log_path);
    for (std::string line; std::getline(in, line);)
      if (!line.empty() && nlohmann::json::parse(line).value("iteration", 0) <= s.iteration) kept.push_back(line);
    std::ofstream out(log_path, std::ios::trunc);
    for (const auto& line : kept) out << line << '\n';
    spdlog::info("resumed {} at iteration {}", checkpoint.string(), s.iteration);
  } else {
    std::ofstream(log_path, std::ios::trunc);
  }
  std::ofstream(s.run_dir / "config.toml") << to_toml(s.config);
  std::ofstream log(log_path, std::ios::app);
  while (s.iteration < s.config.run.iterations) {
    const IterationMetrics m = s.iterate();
    nlohmann::json j{{"iteration", m.iteration}, {"samples", m.samples}, {"samples_per_s", m.samples_per_s},
                     {"rollout_s", m.rollout_s}, {"update_s", m.update_s}, {"episodes", m.episodes},
                     {"episode_return", m.episode_return}, {"final_iou", m.final_iou}, {"goal_rate", m.goal_rate},
                     {"mean_iou", m.mean_iou}, {"policy_loss", m.policy_loss}, {"value_loss", m.value_loss},
                     {"entropy", m.entropy}, {"approx_kl", m.approx_kl}, {"clip_fraction", m.clip_fraction},
                     {"ppo_updates", m.ppo_updates},
                     {"vtrace_value_loss", m.vtrace_value_loss}, {"vtrace_rho", m.vtrace_rho},
                     {"vtrace_rho_clipped", m.vtrace_rho_clipped}, {"vtrace_target", m.vtrace_target},
                     {"vtrace_updates", m.vtrace_updates}, {"final_rotation_error_deg", m.final_rotation_deg},
                     {"final_proj2d_px", m.final_proj2d_px}};
    if (m.evaluated)
      j["heldout"] = {{"iou", m.heldout_iou}, {"proj2d_5px", m.heldout_proj2d_5px}, {"add_0.1d", m.heldout_add_01d},
                      {"iou_initial", m.heldout_iou_initial}, {"proj2d_5px_initial", m.heldout_proj2d_5px_initial},
                      {"add_0.1d_initial", m.heldout_add_01d_initial}};
    log << j.dump() << '\n' << std::flush;
    if (s.iteration % s.config.run.checkpoint_every == 0 || s.iteration == s.config.run.iterations)
      save_checkpoint(checkpoint);
    if (on_iteration) on_iteration(m);
  }
}

std::vector<SearchResult> refine_with_policy(vulkan::Context& ctx, const BopDataset& dataset,
                                             std::span<const EpisodeStart> starts,
                                             const std::filesystem::path& checkpoint, int steps,
                                             TargetSource target, BoxSource box,
                                             const std::function<void(int, int)>& progress) {
  torch::serialize::InputArchive archive, model;
  try {
    archive.load_from(checkpoint.string());
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + checkpoint.string() + " cannot be read: " + e.what_without_backtrace());
  }
  c10::IValue text;
  archive.read("config", text);
  TrainConfig config = parse_train_config(text.toStringRef(), checkpoint.string() + " (its config)");
  config.env.target = target;
  // A mask-channel state has no box in it, so a box source asked for would be silently ignored.
  if (config.env.observation.target_channel == TargetChannel::kMask && box == BoxSource::kInitial)
    throw std::invalid_argument("checkpoint " + checkpoint.string() +
                                " was trained with target_channel = \"mask\": its state shows the target mask, "
                                "not a box, so box source 'initial' does not apply (drop --box)");
  torch::set_num_threads(config.run.threads);
  PolicyNet net(config.network, config.env.observation.width, config.env.observation.height);
  archive.read("model", model);
  net->load(model);
  net->eval();
  std::vector<SearchResult> results(starts.size());
  if (starts.empty()) return results;
  const int obj_id = starts.front().annotation->obj_id;
  for (const EpisodeStart& s : starts)
    if (s.annotation->obj_id != obj_id) throw std::invalid_argument("refine_with_policy: one object at a time");
  const Mesh full = load_mesh(dataset.objects().at(obj_id).model);
  const Mesh mesh = make_lod(ctx, full, "auto", std::max(config.env.frame.width, config.env.frame.height)).mesh;
  const GreedyRun run = run_greedy(ctx, dataset, mesh, config, net, starts, steps, box, progress);
  for (size_t i = 0; i < starts.size(); ++i) {
    results[i].pose = run.final_pose[i];
    results[i].iou_initial = run.iou_initial[i];
    results[i].iou = run.iou_final[i];
    results[i].trajectory = run.trajectory[i];
    results[i].steps = int(run.trajectory[i].size()) - 1;
  }
  return results;
}

}  // namespace posefree
