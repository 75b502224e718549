// PFRL's off-policy value updates with n-step V-trace targets from the priority replay
// (train/updates.h).
#include <cmath>

#include "train/losses.h"
#include "train/returns.h"
#include "train/updates.h"

namespace posefree {

VtraceMetrics vtrace_update(Learner& learner, RolloutStore& store, int count) {
  const TrainConfig& config = learner.config;
  const int n = config.vtrace.n_steps;
  const auto& o = config.env.observation;
  const bool discrete = config.network.discrete;
  const rl::VtraceParams params{float(config.ppo.gamma), float(config.vtrace.rho_bar), float(config.vtrace.c_bar)};
  PolicyNet& net = learner.net;
  VtraceMetrics m;
  double rho_sum = 0, rho_clipped = 0, target_sum = 0, loss_sum = 0;
  int64_t positions = 0;
  for (int u = 0; u < count; ++u) {
    const auto slots = store.replay().sample(size_t(config.vtrace.batch));
    const int64_t S = int64_t(slots.size());
    // Each segment's n + 1 states, n actions and behaviour log-probabilities.
    auto states = torch::empty({S, n + 1, o.height, o.width, kStateChannels}, torch::kUInt8);
    auto actions = torch::empty({S, n, discrete ? 2 : kContinuousActionSize}, discrete ? torch::kInt64 : torch::kFloat32);
    auto behaviour = torch::empty({S, n});
    std::vector<RolloutStore::Segment> where(S);
    for (int64_t s = 0; s < S; ++s) {
      const RolloutStore::Segment w = where[s] = store.segment(slots[s]);
      states[s].copy_(w.rollout->states.narrow(0, w.t, n + 1).select(1, w.b));
      actions[s].copy_(w.rollout->actions.narrow(0, w.t, n).select(1, w.b));
      behaviour[s].copy_(w.rollout->log_probs.narrow(0, w.t, n).select(1, w.b));
    }
    const PolicyOutput out = net->forward(states.reshape({S * (n + 1), o.height, o.width, kStateChannels}));
    const auto values = out.value.reshape({S, n + 1});
    torch::Tensor current;
    {
      torch::NoGradGuard no_grad;
      PolicyOutput first{out.rotation.reshape({S, n + 1, -1}).narrow(1, 0, n).reshape({S * n, -1}),
                         out.translation.reshape({S, n + 1, -1}).narrow(1, 0, n).reshape({S * n, -1}),
                         values.narrow(1, 0, n).reshape({-1})};
      current = log_prob(first, net->log_std, discrete, actions.reshape({S * n, -1})).reshape({S, n});
    }
    const auto log_rhos = (current - behaviour).contiguous();
    const auto v = values.detach().contiguous();
    std::vector<float> targets(size_t(S) * n), mask(size_t(S) * n, 0.f);
    std::vector<double> priorities(S);
    for (int64_t s = 0; s < S; ++s) {
      const Rollout& r = *where[s].rollout;
      std::vector<float> rew(n);
      std::vector<uint8_t> term(n), trunc(n), val(n);
      for (int q = 0; q < n; ++q) {
        const size_t k = r.index(where[s].t + q, where[s].b);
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
    const auto keep = torch::from_blob(mask.data(), {S * n}).nonzero().squeeze(1);
    // A rank whose segments hold no valid step still joins the others' step, with no gradient.
    const bool has_loss = keep.numel() > 0;
    if (!learner.any(has_loss)) continue;
    learner.optimizer.zero_grad();
    if (has_loss) {
      const auto loss = vtrace_value_loss(values.narrow(1, 0, n).reshape({-1}).index_select(0, keep),
                                          torch::from_blob(targets.data(), {S * n}).index_select(0, keep),
                                          config.ppo.value_coef);
      loss.backward();
      loss_sum += loss.item<double>();
    }
    learner.step(keep.numel());
    store.replay().update(slots, priorities);
    ++m.updates;
    m.samples += S * (n + 1);
  }
  if (m.updates) m.value_loss = loss_sum / m.updates;
  if (positions) m.rho = rho_sum / positions, m.rho_clipped = rho_clipped / positions, m.target = target_sum / positions;
  return m;
}

}  // namespace posefree
