// PPO's update on a fresh rollout (train/updates.h).
#include "train/losses.h"
#include "train/updates.h"

namespace posefree {

PpoMetrics ppo_update(Learner& learner, const Rollout& r, double imitation_coef) {
  const TrainConfig& config = learner.config;
  const PpoConfig& ppo = config.ppo;
  PpoMetrics m;
  std::vector<int64_t> valid;
  for (int64_t k = 0; k < int64_t(r.T) * r.B; ++k)
    if (r.valid[k]) valid.push_back(k);
  if (learner.any(valid.empty())) return m;  // with several ranks: all skip, or none
  const int64_t steps = int64_t(r.T) * r.B;
  const auto& o = config.env.observation;
  const auto states = r.states.narrow(0, 0, r.T).reshape({steps, o.height, o.width, kStateChannels});
  const auto actions = r.actions.reshape({steps, -1});
  const auto old_log_probs = r.log_probs.reshape({-1});
  const auto advantages = torch::from_blob(const_cast<float*>(r.advantages.data()), {steps});
  const auto returns = torch::from_blob(const_cast<float*>(r.returns.data()), {steps});
  torch::Tensor old_rotation_log_probs, rotation_only, translation_only;
  if (ppo.head_baselines) {
    old_rotation_log_probs = r.rotation_log_probs.reshape({-1});
    rotation_only = torch::from_blob(const_cast<float*>(r.rotation_only.data()), {steps});
    translation_only = torch::from_blob(const_cast<float*>(r.translation_only.data()), {steps});
  }
  const bool imitate = imitation_coef > 0 && r.teacher_rotation.defined();
  torch::Tensor teacher_rotation, teacher_translation, labelled;
  if (imitate) {
    teacher_rotation = r.teacher_rotation.reshape({steps, -1});
    teacher_translation = r.teacher_translation.reshape({steps, -1});
    labelled = torch::tensor(std::vector<int64_t>(r.labelled.begin(), r.labelled.end())).to(torch::kBool);
  }
  const auto normalized = [&](const torch::Tensor& adv) {
    return ppo.normalize_advantages ? normalize_advantages(adv) : adv;
  };
  PolicyNet& net = learner.net;
  const auto valid_index = torch::tensor(valid, torch::kInt64);
  // Minibatches per epoch: this rank's ceil(valid / batch), or with several ranks their mean, so
  // that all take the same steps (a rank with fewer valid steps starts its order again).
  const int64_t n_valid = int64_t(valid.size());
  const int64_t minibatches = learner.agreed_count((n_valid + ppo.batch - 1) / ppo.batch);
  bool stop = false;
  for (int epoch = 0; epoch < ppo.epochs && !stop; ++epoch) {
    const auto order = valid_index.index_select(0, torch::randperm(n_valid, learner.generator));
    for (int64_t k = 0; k < minibatches; ++k) {
      const int64_t first = (k * ppo.batch) % n_valid;
      const auto idx = order.narrow(0, first, std::min<int64_t>(ppo.batch, n_valid - first));
      const PolicyOutput out = net->forward(states.index_select(0, idx));
      const auto adv = advantages.index_select(0, idx);
      const auto a = actions.index_select(0, idx);
      const auto old_lp = old_log_probs.index_select(0, idx);
      std::vector<Surrogate> surrogates;
      if (ppo.head_baselines) {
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
                                    entropy(out, net->log_std, config.network.discrete), ppo.clip,
                                    ppo.value_coef, ppo.entropy_coef);
      // The KL is measured before this minibatch's step: the policy has moved far enough.
      if (ppo.target_kl > 0 && learner.any(loss.approx_kl > 1.5 * ppo.target_kl)) {
        stop = true;
        break;
      }
      torch::Tensor total = loss.total;
      if (imitate) {
        const auto keep = labelled.index_select(0, idx).nonzero().squeeze(1);
        if (keep.numel() > 0) {
          const auto chosen = idx.index_select(0, keep);
          const ImitationLoss il = imitation_loss(out.rotation.index_select(0, keep), out.translation.index_select(0, keep),
                                                  teacher_rotation.index_select(0, chosen),
                                                  teacher_translation.index_select(0, chosen));
          total = total + imitation_coef * il.total;
          m.imitation_loss += il.total.item<double>();
        }
      }
      learner.optimizer.zero_grad();
      total.backward();
      learner.step(idx.size(0));
      ++m.updates;
      m.policy_loss += loss.policy.item<double>();
      m.value_loss += loss.value.item<double>();
      m.entropy += loss.entropy.item<double>();
      m.approx_kl += loss.approx_kl;
      m.clip_fraction += loss.clip_fraction;
      m.samples += idx.size(0);
    }
  }
  if (m.updates > 0) {
    const double n = m.updates;
    m.policy_loss /= n, m.value_loss /= n, m.entropy /= n, m.approx_kl /= n, m.clip_fraction /= n;
    m.imitation_loss /= n;
  }
  return m;
}

}  // namespace posefree
