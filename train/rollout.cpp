#include "train/rollout.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "train/returns.h"
#include "train/teacher.h"

namespace posefree {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void allocate(Rollout& r, const TrainConfig& config, const RolloutOptions& options) {
  const int T = r.T = config.ppo.rollout_steps, B = r.B = config.env.num_envs;
  const auto& o = config.env.observation;
  const size_t steps = size_t(T) * B;
  r.states = torch::empty({T + 1, B, o.height, o.width, kStateChannels}, torch::kUInt8);
  r.target_crops = config.network.predicts_mask() ? torch::empty({T + 1, B, o.height, o.width}, torch::kUInt8)
                                            : torch::Tensor();
  r.actions = config.network.discrete ? torch::empty({T, B, 2}, torch::kInt64) : torch::empty({T, B, 7});
  r.log_probs = torch::empty({T, B});
  r.rewards.assign(steps, 0.f);
  r.values.assign(steps + B, 0.f);
  r.terminated.assign(steps, 0);
  r.truncated.assign(steps, 0);
  r.valid.assign(steps, 0);
  r.labelled.assign(steps, 0);
  if (options.teacher_targets || options.teacher_share > 0) {
    r.teacher_rotation = torch::zeros({T, B, kNumDiscreteActions});
    r.teacher_translation = torch::zeros({T, B, kNumDiscreteActions});
  }
  if (options.head_baselines) {
    r.rotation_log_probs = torch::empty({T, B});
    r.rotation_only.assign(steps, 0.f);
    r.translation_only.assign(steps, 0.f);
  }
}

std::vector<DiscreteAction> discrete_actions(const torch::Tensor& actions) {
  const auto a = actions.contiguous();
  const int64_t* p = a.data_ptr<int64_t>();
  std::vector<DiscreteAction> out(size_t(a.size(0)));
  for (size_t i = 0; i < out.size(); ++i) out[i] = {int(p[2 * i]), int(p[2 * i + 1])};
  return out;
}

std::vector<ContinuousAction> continuous_actions(const torch::Tensor& actions) {
  const auto a = actions.contiguous();
  std::vector<ContinuousAction> out(size_t(a.size(0)));
  for (size_t i = 0; i < out.size(); ++i) out[i] = continuous_action(a.data_ptr<float>() + 7 * i);
  return out;
}

}  // namespace

torch::Tensor state_tensor(const BatchEnv& env) {
  const auto& o = env.config().observation;
  return torch::from_blob(const_cast<uint8_t*>(env.observations().data()),
                          {env.num_envs(), o.height, o.width, kStateChannels}, torch::kUInt8);
}

RolloutLog collect_rollout(BatchEnv& env, PolicyNet& net, const TrainConfig& config,
                           const RolloutOptions& options, Rollout& r) {
  allocate(r, config, options);
  const int T = r.T, B = r.B;
  const bool discrete = config.network.discrete;
  const bool teacher = r.teacher_rotation.defined();
  const ActionScores layout = env.config().action_scores;
  if ((teacher || options.head_baselines) && (layout == ActionScores::kNone || !discrete))
    throw std::logic_error("rollout: teacher targets and head baselines need discrete action scores");
  RolloutLog log;
  // Step t's draws from each episode's own slot: the policy's noise and DAgger's coin, which says
  // where the teacher acts (`leads`). They are drawn a step ahead, so that the environment scores
  // the states the teacher will act from whatever its labelling pattern says
  // (EnvConfig::action_scores_every).
  const int64_t draws = action_draws(discrete);
  torch::Tensor u;
  std::vector<uint8_t> leads(B, 0);
  const auto draw_step = [&](int t) {
    u = slot_uniforms(options.exploration_seed, env.config().first_slot, B, t, draws + 1);
    if (options.teacher_share <= 0) return;
    const auto coin = u.accessor<double, 2>();
    for (int b = 0; b < B; ++b) leads[b] = coin[b][draws] < float(options.teacher_share);
    if (teacher) env.request_action_scores(leads);
  };
  draw_step(0);
  auto t0 = Clock::now();
  env.reset(options.reset_seed);
  log.env_s += since(t0);
  std::vector<double> returns(B, 0.0);
  std::vector<int> best_rotation(B), best_translation(B);
  double iou_sum = 0;
  int64_t teacher_steps = 0;
  for (int t = 0; t <= T; ++t) {
    t0 = Clock::now();
    const torch::Tensor states = state_tensor(env);
    r.states[t].copy_(states);  // the one copy: the environment reuses its buffer
    if (r.target_crops.defined()) {
      if (env.target_crops().size() != size_t(r.target_crops[t].numel()))
        throw std::logic_error("rollout: network.mask_head / segmenter needs the environment's target crops");
      r.target_crops[t].copy_(torch::from_blob(const_cast<uint8_t*>(env.target_crops().data()),
                                               r.target_crops[t].sizes(), torch::kUInt8));
    }
    torch::Tensor actions;
    {
      torch::NoGradGuard no_grad;
      const PolicyOutput out = net->forward(states);
      std::copy_n(out.value.contiguous().data_ptr<float>(), B, r.values.begin() + size_t(t) * B);
      if (t < T) {
        // The teacher's view of the states the episodes are in now (scored by the last reset/step),
        // with condition_on_student valued beside the student's own greedy ops.
        if (teacher) {
          const int n = action_score_count(layout);
          const double temperature = config.imitation.temperature;
          const torch::Tensor greedy =
              config.imitation.condition_on_student ? greedy_actions(out, discrete).contiguous() : torch::Tensor();
          const int64_t* student = greedy.defined() ? greedy.data_ptr<int64_t>() : nullptr;  // {rotation, translation}
          for (int b = 0; b < B; ++b) {
            if (!env.action_scores_valid()[b]) continue;
            const auto row = env.action_scores().subspan(size_t(b) * n, n);
            const TeacherTargets targets = teacher_targets(
                row, layout, temperature,
                student ? std::optional(StudentOps{int(student[2 * b]), int(student[2 * b + 1])}) : std::nullopt,
                config.imitation.noop_margin);
            r.teacher_rotation[t][b].copy_(torch::from_blob(const_cast<float*>(targets.rotation.data()), {kNumDiscreteActions}));
            r.teacher_translation[t][b].copy_(torch::from_blob(const_cast<float*>(targets.translation.data()), {kNumDiscreteActions}));
            best_rotation[b] = targets.best_rotation, best_translation[b] = targets.best_translation;
            r.labelled[r.index(t, b)] = 1;
          }
        }
        ActionSample s = sample_actions(out, net->log_std, discrete, u.narrow(1, 0, draws));
        if (options.teacher_share > 0) {
          // Labelled steps take the teacher's action with probability `share`; the behaviour is
          // the mixture mu(a) = share [a = teacher's] + (1 - share) pi(a).
          auto a = s.actions.accessor<int64_t, 2>();
          std::vector<float> share(B, 0.f), is_teachers(B, 0.f);
          for (int b = 0; b < B; ++b) {
            if (!r.labelled[r.index(t, b)]) continue;
            share[b] = float(options.teacher_share);
            if (leads[b]) {
              a[b][0] = best_rotation[b], a[b][1] = best_translation[b];
              ++teacher_steps;
            }
            is_teachers[b] = a[b][0] == best_rotation[b] && a[b][1] == best_translation[b];
          }
          const auto pi = log_prob(out, net->log_std, discrete, s.actions).exp();
          const auto w = torch::from_blob(share.data(), {B});
          s.log_prob = torch::log(w * torch::from_blob(is_teachers.data(), {B}) + (1.0f - w) * pi);
        }
        r.actions[t].copy_(s.actions);
        r.log_probs[t].copy_(s.log_prob);
        if (options.head_baselines)
          r.rotation_log_probs[t].copy_(categorical_log_prob(out.rotation, s.actions.select(1, 0)));
        actions = s.actions;
      }
    }
    log.inference_s += since(t0);
    if (t == T) break;
    // The single-op rewards of the chosen ops, from the state before the step.
    if (options.head_baselines) {
      const int n = action_score_count(layout);
      const auto a = actions.accessor<int64_t, 2>();
      for (int b = 0; b < B; ++b) {
        if (!env.action_scores_valid()[b]) continue;
        const auto row = env.action_scores().subspan(size_t(b) * n, n);
        r.rotation_only[r.index(t, b)] = action_score(row, layout, int(a[b][0]), 0);
        r.translation_only[r.index(t, b)] = action_score(row, layout, 0, int(a[b][1]));
      }
    }
    if (t + 1 < T) draw_step(t + 1);  // state T only bootstraps the values
    t0 = Clock::now();
    if (discrete) env.step(discrete_actions(actions));
    else env.step(continuous_actions(actions));
    log.env_s += since(t0);
    for (int b = 0; b < B; ++b) {
      const size_t k = r.index(t, b);
      const StepInfo& info = env.infos()[b];
      r.valid[k] = !info.reset;
      r.rewards[k] = env.rewards()[b];
      r.terminated[k] = env.terminated()[b];
      r.truncated[k] = env.truncated()[b];
      if (!r.valid[k]) continue;
      ++log.samples;
      returns[b] += r.rewards[k];
      iou_sum += info.iou;
      if (r.terminated[k] || r.truncated[k]) {
        log.ended.push_back({env.start(b).annotation, env.pose(b), info.iou, returns[b], bool(r.terminated[k])});
        returns[b] = 0;
      }
    }
  }
  log.mean_iou = log.samples ? iou_sum / double(log.samples) : 0;
  log.teacher_steps = log.samples ? double(teacher_steps) / double(log.samples) : 0;
  r.advantages.assign(size_t(T) * B, 0.f);
  r.returns.assign(size_t(T) * B, 0.f);
  rl::gae({T, B, r.rewards, r.terminated, r.truncated, r.valid, r.values}, float(config.ppo.gamma),
          float(config.ppo.gae_lambda), r.advantages, r.returns);
  return log;
}

}  // namespace posefree
