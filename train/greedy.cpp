#include "train/greedy.h"

#include <map>

#include "train/checkpoint.h"
#include "train/policy_refiner.h"
#include "train/rollout.h"

namespace posefree {

GreedyRun run_greedy(vulkan::Context& ctx, const BopDataset& dataset, const ObjectMeshes& meshes,
                     const TrainConfig& config, PolicyNet& net, std::span<const EpisodeStart> starts,
                     int steps, BoxSource box, const std::function<void(int, int)>& progress) {
  GreedyRun run;
  const size_t n = starts.size();
  run.final_pose.resize(n);
  run.iou_initial.resize(n);
  run.iou_final.resize(n);
  run.trajectory.resize(n);
  run.iou_trajectory.resize(n);
  run.steps.assign(n, 0);
  if (n == 0) return run;
  // The environment hands out the fixed starts in order; which start a slot holds is found by
  // its annotation (one annotation may start several episodes).
  std::map<const BopAnnotation*, std::vector<size_t>> index_of;
  for (size_t i = 0; i < n; ++i) index_of[starts[i].annotation].push_back(i);
  EnvConfig env_config = config.env;
  env_config.num_envs = int(std::min<size_t>(n, 64));
  env_config.max_steps = std::max(steps, 1);
  env_config.box = box;
  env_config.box_jitter = 0;  // a detector's errors are training's augmentation: boxes here are as given
  env_config.action_scores = ActionScores::kNone;
  BatchEnv env(ctx, dataset, meshes, EpisodeSource::fixed({starts.begin(), starts.end()}), env_config);
  env.reset();
  std::vector<int> slot_start(env.num_envs(), -1);
  std::map<const BopAnnotation*, size_t> used;
  auto bind = [&](int i) {
    const auto& list = index_of.at(env.start(i).annotation);
    slot_start[i] = int(list[used[env.start(i).annotation]++]);
    run.iou_initial[slot_start[i]] = env.infos()[i].iou;
    run.trajectory[slot_start[i]].push_back(env.pose(i));
    run.iou_trajectory[slot_start[i]].push_back(env.infos()[i].iou);
  };
  for (int i = 0; i < env.num_envs(); ++i)
    if (env.infos()[i].active) bind(i);
  if (steps == 0) {  // nothing to refine: the starts are the results
    for (size_t i = 0; i < n; ++i) run.final_pose[i] = starts[i].initial, run.iou_final[i] = run.iou_initial[i];
    return run;
  }
  size_t finished = 0;
  int step_calls = 0;
  const bool discrete = config.network.discrete;
  while (finished < n) {
    torch::Tensor actions;
    {
      torch::NoGradGuard no_grad;
      const PolicyOutput out = net->forward(state_tensor(env));
      actions = greedy_actions(out, discrete).contiguous();
    }
    if (discrete) {
      std::vector<DiscreteAction> d(size_t(env.num_envs()));
      for (size_t i = 0; i < d.size(); ++i)
        d[i] = {int(actions[int64_t(i)][0].item<int64_t>()), int(actions[int64_t(i)][1].item<int64_t>())};
      env.step(d);
    } else {
      std::vector<ContinuousAction> c(size_t(env.num_envs()));
      for (size_t i = 0; i < c.size(); ++i) c[i] = continuous_action(actions.data_ptr<float>() + kContinuousActionSize * i);
      env.step(c);
    }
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
      run.iou_trajectory[s].push_back(info.iou);
      ++run.steps[s];
      if (env.terminated()[i] || env.truncated()[i]) {
        run.final_pose[s] = env.pose(i);
        run.iou_final[s] = info.iou;
        while (int(run.trajectory[s].size()) <= steps) {
          run.trajectory[s].push_back(env.pose(i));
          run.iou_trajectory[s].push_back(info.iou);
        }
        ++finished;
        if (progress) progress(int(finished), int(n));
      }
    }
    if (step_calls > (steps + 2) * int(n)) throw std::logic_error("policy refinement did not finish");
  }
  return run;
}

TrainConfig checkpoint_training_config(const std::filesystem::path& checkpoint) {
  return checkpoint_config(checkpoint);
}

struct PolicyRefiner::State {
  vulkan::Context& ctx;
  const BopDataset& dataset;
  PolicyRefineConfig refine;
  TrainedPolicy policy;
  ObjectMeshes meshes;
};

PolicyRefiner::PolicyRefiner(vulkan::Context& ctx, const BopDataset& dataset, std::span<const int> objects,
                             const std::filesystem::path& checkpoint, const PolicyRefineConfig& refine) {
  TrainedPolicy policy = load_policy(checkpoint);
  TrainConfig& config = policy.config;
  config.env.target = refine.target;
  // A mask-channel state has no box in it, so a box source asked for would be silently ignored.
  if (config.env.observation.target_channel == TargetChannel::kMask && refine.box == BoxSource::kInitial)
    throw std::invalid_argument("checkpoint " + checkpoint.string() +
                                " was trained with target_channel = \"mask\": its state shows the target mask, "
                                "not a box, so box source 'initial' does not apply (drop --box)");
  ObjectMeshes meshes = load_object_meshes(ctx, dataset, objects, refine.lod,
                                           std::max(config.env.frame.width, config.env.frame.height));
  torch::set_num_threads(config.run.threads);  // process-wide: once, not per batch
  state_.reset(new State{ctx, dataset, refine, std::move(policy), std::move(meshes)});
}

PolicyRefiner::~PolicyRefiner() = default;

std::vector<SearchResult> PolicyRefiner::refine(std::span<const EpisodeStart> starts,
                                                const std::function<void(int, int)>& progress) const {
  State& s = *state_;
  const PolicyRefineConfig& refine = s.refine;
  const TrainConfig& config = s.policy.config;
  std::vector<SearchResult> results(starts.size());
  if (starts.empty()) return results;
  const GreedyRun run =
      run_greedy(s.ctx, s.dataset, s.meshes, config, s.policy.net, starts, refine.steps, refine.box, progress);
  for (size_t i = 0; i < starts.size(); ++i) {
    results[i].pose = run.final_pose[i];
    results[i].iou_initial = run.iou_initial[i];
    results[i].iou = run.iou_final[i];
    results[i].score_initial = results[i].iou_initial;  // a policy's own measure is the IoU
    results[i].score = results[i].iou;
    results[i].trajectory = run.trajectory[i];
    results[i].steps = run.steps[i];
    if (refine.keep == PolicyKeep::kBestIou) {
      // Step k's result is the highest-IoU pose of steps 0..k (the first of equals): what the
      // refiner would return if stopped after k steps.
      size_t best = 0;
      for (size_t k = 0; k < results[i].trajectory.size(); ++k) {
        if (run.iou_trajectory[i][k] > run.iou_trajectory[i][best]) best = k;
        results[i].trajectory[k] = run.trajectory[i][best];
      }
      results[i].pose = run.trajectory[i][best];
      results[i].iou = results[i].score = run.iou_trajectory[i][best];
    }
    // Each step renders the pose twice: in the reward frame (its IoU) and at the zoom (the state).
    results[i].renders = 2 * (int64_t(run.steps[i]) + 1);
  }
  return results;
}

}  // namespace posefree
