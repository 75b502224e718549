// The imitation update of renderer-labelled training (train/updates.h): DAgger's supervised step
// on the aggregate of the stored rollouts' labelled states.
#include "train/losses.h"
#include "train/updates.h"

namespace posefree {

ImitationMetrics imitation_update(Learner& learner, const RolloutStore& store, int64_t new_labelled) {
  const TrainConfig& config = learner.config;
  const ImitationConfig& im = config.imitation;
  const auto& o = config.env.observation;
  ImitationMetrics m;
  // Every labelled state of the stored rollouts: (rollout, index).
  std::vector<std::pair<int, int64_t>> pool;
  for (size_t i = 0; i < store.size(); ++i) {
    const Rollout& r = store.rollout(i);
    for (int64_t k = 0; k < int64_t(r.labelled.size()); ++k)
      if (r.labelled[k]) pool.push_back({int(i), k});
  }
  // With several ranks, all skip when any has nothing to learn from, and all take the steps
  // their mean count of new labels asks for.
  if (learner.any(pool.empty() || new_labelled <= 0)) return m;
  new_labelled = learner.agreed_count(new_labelled);
  const int64_t steps = std::max<int64_t>(1, (int64_t(im.epochs) * new_labelled + im.batch - 1) / im.batch);
  PolicyNet& net = learner.net;
  const bool learns_mask = config.network.predicts_mask();
  for (int64_t u = 0; u < steps; ++u) {
    const int64_t n = std::min<int64_t>(im.batch, int64_t(pool.size()));
    const auto pick = torch::randint(int64_t(pool.size()), {n}, learner.generator, torch::kInt64);
    auto states = torch::empty({n, o.height, o.width, kStateChannels}, torch::kUInt8);
    auto teacher_rotation = torch::empty({n, kNumDiscreteActions});
    auto teacher_translation = torch::empty({n, kNumDiscreteActions});
    auto crops = learns_mask ? torch::empty({n, o.height, o.width}, torch::kUInt8) : torch::Tensor();
    std::vector<float> returns(n);
    const int64_t* p = pick.data_ptr<int64_t>();
    for (int64_t j = 0; j < n; ++j) {
      const auto [which, k] = pool[size_t(p[j])];
      const Rollout& r = store.rollout(size_t(which));
      const int t = int(k / r.B), b = int(k % r.B);
      states[j].copy_(r.states[t][b]);
      teacher_rotation[j].copy_(r.teacher_rotation[t][b]);
      teacher_translation[j].copy_(r.teacher_translation[t][b]);
      returns[j] = r.returns[size_t(k)];
      if (learns_mask) crops[j].copy_(r.target_crops[t][b]);
    }
    const PolicyOutput out = net->forward(states);
    const ImitationLoss il = imitation_loss(out.rotation, out.translation, teacher_rotation, teacher_translation);
    const auto value_loss = 0.5 * (out.value - torch::from_blob(returns.data(), {n})).pow(2).mean();
    auto total = il.total + config.ppo.value_coef * value_loss;
    if (learns_mask) {
      const auto ml = mask_loss(out.mask, crops);
      total = total + im.mask_coef * ml;
      m.mask_loss += ml.item<double>();
    }
    learner.optimizer.zero_grad();
    total.backward();
    learner.step(n);
    ++m.updates;
    m.samples += n;
    m.loss += il.total.item<double>();
    m.kl_rotation += il.kl_rotation, m.kl_translation += il.kl_translation;
    m.agreement_rotation += il.agreement_rotation, m.agreement_translation += il.agreement_translation;
    m.value_loss += value_loss.item<double>();
  }
  const double u = m.updates;
  m.loss /= u, m.kl_rotation /= u, m.kl_translation /= u, m.agreement_rotation /= u;
  m.agreement_translation /= u, m.value_loss /= u, m.mask_loss /= u;
  return m;
}

}  // namespace posefree
