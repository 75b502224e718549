#include "train/trainer.h"

#include <chrono>
#include <fstream>
#include <optional>
#include <set>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "envs/batch_env.h"
#include "envs/bop_results.h"
#include "envs/evaluation.h"
#include "envs/pose_metrics.h"
#include "train/checkpoint.h"
#include "train/data_split.h"
#include "train/distributed.h"
#include "train/greedy.h"
#include "train/metrics_log.h"
#include "train/policy.h"
#include "train/rollout.h"
#include "train/rollout_store.h"
#include "train/updates.h"
#include "train/weight_average.h"

namespace posefree {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Rank r's seed of minibatch order and replay sampling: rank 0 keeps run.seed, so that a
// one-rank run is the single-process run. Episodes and exploration are seeded by run.seed and
// the global slot on every rank (EnvConfig::first_slot, slot_uniforms()).
uint64_t rank_seed(uint64_t seed, int rank) { return rank == 0 ? seed : mix_seed(seed, 1'000'003 + uint64_t(rank)); }

}  // namespace

struct Trainer::Impl {
  vulkan::Context& ctx;
  BopDataset dataset;  // with run.extra_datasets merged in
  TrainConfig config;
  std::filesystem::path run_dir;
  uint64_t seed;                          // this rank's minibatches and replay (rank_seed)
  std::unique_ptr<DataParallel> replicas;  // the run's ranks; one: every call is the identity
  ObjectMeshes meshes;
  std::vector<const BopAnnotation*> train_set, extra_set, validation_set, test_set;
  std::map<int, ModelPoints> models;  // logging of pose errors only
  std::unique_ptr<BatchEnv> env;
  PolicyNet net{nullptr};
  PolicyNet average{nullptr};  // with ppo.weights_ema: what is evaluated and written as the policy
  std::unique_ptr<torch::optim::Adam> optimizer;
  torch::Generator generator = at::detail::createCPUGenerator(0);
  RolloutStore store;
  int iteration = 0;
  int64_t samples = 0;
  Timings timings;
  ValidationProgress validation;  // rank 0's is the one that counts (a resumed run reads it from the log)

  Impl(vulkan::Context& c, const TrainConfig& cfg, std::filesystem::path dir, const DistributedConfig& distributed)
      : ctx(c), config(cfg), run_dir(std::move(dir)), seed(rank_seed(cfg.run.seed, distributed.rank)),
        replicas(std::make_unique<DataParallel>(distributed)), store(cfg, mix_seed(seed, 7)) {}

  bool imitating() const { return iteration < config.imitation.iterations; }
  // Which action scores this iteration's rollout needs from the environment.
  ActionScores scores_needed() const {
    if (imitating() || config.imitation.ppo_coef > 0) return config.imitation.teacher;
    return config.ppo.head_baselines ? ActionScores::kSingle : ActionScores::kNone;
  }
  // The weights the run answers with: the average where there is one.
  PolicyNet answer() const { return average ? average : net; }  // a handle: the same module
  IterationMetrics iterate();
  void log_rollout(const RolloutLog& log, IterationMetrics& m);
  void evaluate(IterationMetrics& m);
};

void Trainer::Impl::log_rollout(const RolloutLog& log, IterationMetrics& m) {
  m.mean_iou = log.mean_iou;
  m.teacher_steps = log.teacher_steps;
  m.episodes = int(log.ended.size());
  if (log.ended.empty()) return;
  for (const EndedEpisode& e : log.ended) {
    m.episode_return += e.episode_return;
    m.final_iou += e.iou;
    m.goal_rate += e.goal;
    const BopAnnotation& a = *e.annotation;  // ground truth: logged, never a loss
    m.final_rotation_deg += rotation_error_deg(e.pose.R, a.pose.R);
    m.final_proj2d_px += proj2d_error(models.at(a.obj_id).points(), e.pose, a.pose, dataset.image_of(a).K);
  }
  const double n = double(log.ended.size());
  m.episode_return /= n, m.final_iou /= n, m.goal_rate /= n, m.final_rotation_deg /= n, m.final_proj2d_px /= n;
}

IterationMetrics Trainer::Impl::iterate() {
  IterationMetrics m;
  m.iteration = iteration + 1;
  m.phase = imitating() ? "imitation" : "ppo";
  const auto t0 = Clock::now();
  if (env->config().action_scores != scores_needed()) env->set_action_scores(scores_needed());
  const RolloutOptions options{
      .reset_seed = mix_seed(config.run.seed, uint64_t(iteration)),
      .exploration_seed = mix_seed(config.run.seed + 2, uint64_t(iteration)),
      .teacher_share = imitating() ? teacher_share(config.imitation, m.iteration) : 0.0,
      .teacher_targets = scores_needed() != ActionScores::kNone && (imitating() || config.imitation.ppo_coef > 0),
      .head_baselines = !imitating() && config.ppo.head_baselines};
  generator.set_current_seed(mix_seed(seed + 1, uint64_t(iteration)));
  Rollout r;
  const RolloutLog log = collect_rollout(*env, net, config, options, r);
  timings.env += log.env_s, timings.inference += log.inference_s;
  timings.rollout_samples += log.samples;
  log_rollout(log, m);
  m.rollout_s = since(t0);

  const auto t1 = Clock::now();
  Learner learner{net, *optimizer, config, generator, replicas.get(), average};
  int updates = 0;
  const bool imitating_now = imitating();
  if (imitating_now) {
    int64_t labelled = 0;
    for (uint8_t l : r.labelled) labelled += l;
    store.add(std::move(r));
    const ImitationMetrics im = imitation_update(learner, store, labelled);
    timings.imitation += since(t1);
    timings.update_samples += im.samples;
    updates = m.imitation_updates = im.updates;
    m.imitation_loss = im.loss, m.kl_rotation = im.kl_rotation, m.kl_translation = im.kl_translation;
    m.agreement_rotation = im.agreement_rotation, m.agreement_translation = im.agreement_translation;
    m.value_loss = im.value_loss, m.mask_loss = im.mask_loss;
  } else {
    const PpoMetrics p = ppo_update(learner, r, config.imitation.ppo_coef);
    timings.ppo += since(t1);
    timings.update_samples += p.samples;
    updates = m.ppo_updates = p.updates;
    m.policy_loss = p.policy_loss, m.value_loss = p.value_loss, m.entropy = p.entropy;
    m.approx_kl = p.approx_kl, m.clip_fraction = p.clip_fraction, m.imitation_loss = p.imitation_loss;
    store.add(std::move(r));
  }
  // V-trace serves PPO's critic; the imitation update fits the value to the rollouts' returns.
  if (!imitating_now && config.vtrace.on_off_ratio > 0 && updates > 0) {
    const auto t2 = Clock::now();
    const VtraceMetrics v = vtrace_update(learner, store, std::max(1, updates / config.vtrace.on_off_ratio));
    timings.vtrace += since(t2);
    m.vtrace_value_loss = v.value_loss, m.vtrace_rho = v.rho, m.vtrace_rho_clipped = v.rho_clipped;
    m.vtrace_target = v.target, m.vtrace_updates = v.updates;
  }
  m.update_s = since(t1);
  ++iteration;
  // Every rank's samples and rate summed; the replicas compared (equal steps keep them equal).
  samples += int64_t(replicas->sum(double(log.samples)));
  m.samples = samples;
  m.samples_per_s = replicas->sum(double(log.samples) / (m.rollout_s + m.update_s));
  m.world_size = replicas->world_size();
  m.replica_max_abs_diff = replicas->max_abs_difference(net->parameters());
  m.communication_s = replicas->communication_s() - timings.communication;
  timings.communication = replicas->communication_s();
  if (config.run.eval_every > 0 && iteration % config.run.eval_every == 0) evaluate(m);
  return m;
}

void Trainer::Impl::evaluate(IterationMetrics& m) {
  // The first eval_episodes instances of every object of the validation block (the held-out
  // images where there is none), each from eval_repeats seeds' noise.
  const bool validating = !validation_set.empty();
  std::map<int, std::vector<const BopAnnotation*>> by_object;
  for (const BopAnnotation* a : validating ? validation_set : test_set)
    if (int(by_object[a->obj_id].size()) < config.run.eval_episodes) by_object[a->obj_id].push_back(a);
  std::vector<const BopAnnotation*> chosen;
  for (const auto& [id, list] : by_object) chosen.insert(chosen.end(), list.begin(), list.end());
  std::vector<EpisodeStart> starts;
  for (int k = 0; k < config.run.eval_repeats; ++k) {
    const auto draw = noisy_starts(chosen, config.noise, mix_seed(config.run.seed, 99 + uint64_t(k)));
    starts.insert(starts.end(), draw.begin(), draw.end());
  }
  if (starts.empty()) return;
  PolicyNet policy = answer();
  const GreedyRun run = run_greedy(ctx, dataset, meshes, config, policy, starts, config.run.eval_steps,
                                   config.run.eval_box);
  // The same metrics as posefree eval (envs/evaluation.h), LINEMOD's symmetric objects by ADD-S.
  const auto symmetric = linemod_symmetric_objects();
  const EvalConfig eval{.symmetric = {symmetric.begin(), symmetric.end()}};
  std::vector<EpisodeStart> refined(starts.begin(), starts.end());
  std::vector<BopResult> initial_csv, refined_csv;
  for (size_t i = 0; i < starts.size(); ++i) {
    refined[i].initial = run.final_pose[i];
    const BopAnnotation& a = *starts[i].annotation;
    initial_csv.push_back({a.scene_id, a.im_id, a.obj_id, run.iou_initial[i], starts[i].initial});
    refined_csv.push_back({a.scene_id, a.im_id, a.obj_id, run.iou_final[i], run.final_pose[i]});
  }
  // Both pose sets as BOP results, for posefree eval's full tables (score = IoU in the reward
  // frame). Every rank evaluates (the same starts, the same network: the same figures, and no
  // rank waits on another's evaluation); rank 0 writes.
  if (replicas->is_root()) {
    std::filesystem::create_directories(run_dir);
    const std::string prefix = validating ? "validation" : "heldout";
    write_bop_results(run_dir / (prefix + "_initial.csv"), initial_csv);
    write_bop_results(run_dir / (prefix + "_refined.csv"), refined_csv);
  }
  const AccuracyReport after = report(evaluate_estimates(dataset, refined, eval), eval);
  const AccuracyReport before = report(evaluate_estimates(dataset, starts, eval), eval);
  const auto held_out = [&](const Accuracy& a, const Accuracy& b, int obj_id) {
    HeldOut h{.n = a.n};
    for (size_t i = 0; i < starts.size(); ++i) {
      if (obj_id && starts[i].annotation->obj_id != obj_id) continue;
      h.iou += run.iou_final[i] / a.n, h.iou_initial += run.iou_initial[i] / a.n;
    }
    h.add_01d = a.add[2], h.add_01d_initial = b.add[2];
    h.proj2d_5px = a.proj2d[1], h.proj2d_5px_initial = b.proj2d[1];
    return h;
  };
  m.evaluated = true;
  m.eval_set = validating ? "validation" : "held-out";
  m.heldout = held_out(after.all, before.all, 0);
  for (const auto& [id, acc] : after.objects) m.heldout_objects[id] = held_out(acc, before.objects.at(id), id);
}

Trainer::Trainer(vulkan::Context& ctx, const BopDataset& dataset, const TrainConfig& config,
                 const std::filesystem::path& run_dir, const DistributedConfig& distributed)
    : impl_((validate(config), std::make_unique<Impl>(ctx, config, run_dir, distributed))) {
  Impl& s = *impl_;
  torch::set_num_threads(config.run.threads);
  torch::manual_seed(config.run.seed);
  TrainingData data = training_data(dataset, config);
  const std::vector<int> objects = data.objects;
  s.dataset = std::move(data.merged);  // the pointers stay valid: moves keep the images' storage
  s.train_set = std::move(data.train);
  s.extra_set = std::move(data.extra);
  s.validation_set = std::move(data.validation);
  s.test_set = std::move(data.test);
  if (s.train_set.empty())
    throw std::invalid_argument(fmt::format("trainer: no training annotations of objects {}", fmt::join(objects, ", ")));
  if (config.run.validation_fraction > 0 && s.validation_set.empty())
    throw std::invalid_argument(fmt::format(
        "trainer: run.validation_fraction = {} leaves no validation instance of objects {} (each scene's share "
        "rounds to no image): raise it, or use more images", config.run.validation_fraction, fmt::join(objects, ", ")));
  s.meshes = load_object_meshes(ctx, s.dataset, objects, "auto",
                                std::max(config.env.frame.width, config.env.frame.height));
  for (int id : objects) s.models.emplace(id, ModelPoints::of(s.dataset.objects().at(id)));
  EnvConfig env_config = config.env;
  env_config.action_scores = s.scores_needed();
  env_config.action_scores_every = config.imitation.label_every;
  env_config.observation.target_crops = config.network.predicts_mask();  // the mask's label
  env_config.first_slot = int64_t(distributed.rank) * config.env.num_envs;
  s.env = std::make_unique<BatchEnv>(
      ctx, s.dataset, s.meshes,
      EpisodeSource::noisy_ground_truth(s.train_set, config.noise, config.train_noise_min_scale, s.extra_set,
                                        config.run.extra_share),
      env_config);
  s.net = PolicyNet(config.network, config.env.observation.width, config.env.observation.height);
  s.optimizer = std::make_unique<torch::optim::Adam>(s.net->parameters(), torch::optim::AdamOptions(config.ppo.lr));
  s.replicas->broadcast_parameters(s.net->parameters());  // equal already (run.seed); made sure
  if (config.ppo.weights_ema > 0)
    s.average = weight_copy(s.net);
  if (distributed.world_size > 1)
    spdlog::info("rank {} of {}: environment slots {}-{} of {}, minibatch and replay seed {}", distributed.rank,
                 distributed.world_size, env_config.first_slot, env_config.first_slot + config.env.num_envs - 1,
                 int64_t(distributed.world_size) * config.env.num_envs, s.seed);
  spdlog::info("training objects {}: {} training{}{} and {} held-out instances, {} network, {} environments{}",
               fmt::join(objects, ", "), s.train_set.size(),
               s.extra_set.empty() ? std::string()
                                   : fmt::format(" (and {} from extra datasets, {:.0f}% of episodes)",
                                                 s.extra_set.size(), 100 * config.run.extra_share),
               s.validation_set.empty() ? std::string() : fmt::format(", {} validation", s.validation_set.size()),
               s.test_set.size(), config.network.backbone,
               config.env.num_envs,
               config.imitation.iterations > 0
                   ? fmt::format(", {} imitation iterations ({} teacher) before PPO", config.imitation.iterations,
                                 to_string(config.imitation.teacher))
                   : "");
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
  write_checkpoint(path, s.net, *s.optimizer, s.config,
                   {.iteration = s.iteration, .samples = s.samples, .replay_rng = s.store.replay().state().rng},
                   s.average ? &s.average : nullptr);
}

void Trainer::save_policy(const std::filesystem::path& path) const {
  const Impl& s = *impl_;
  write_policy(path, s.answer(), s.config, {.iteration = s.iteration, .samples = s.samples});
}

namespace {

// A new run in a folder that holds an earlier one: its checkpoint and policy files go, so that a
// later --resume cannot continue the earlier run under this one's log, and no best_policy.pt of
// the earlier run is left beside this one's results. (Its metrics.jsonl is truncated next.)
void remove_previous_run(const std::filesystem::path& run_dir) {
  std::string removed;
  for (const char* name : {"checkpoint.pt", "policy.pt", "best_policy.pt"}) {
    std::error_code ec;
    if (std::filesystem::remove(run_dir / name, ec)) removed += (removed.empty() ? "" : ", ") + std::string(name);
    if (ec)
      throw std::runtime_error(fmt::format("cannot remove the earlier run's {} in {}: {}", name, run_dir.string(),
                                           ec.message()));
  }
  if (!removed.empty())
    spdlog::info("a new run in {}: the earlier run's {} removed (--resume continues a run instead)",
                 run_dir.string(), removed);
}

}  // namespace

void Trainer::load_checkpoint(const std::filesystem::path& path) {
  Impl& s = *impl_;
  const CheckpointInfo info = read_checkpoint(path, s.net, *s.optimizer, s.average ? &s.average : nullptr);
  s.replicas->broadcast_parameters(s.net->parameters());  // every rank read the same file: made sure
  s.iteration = info.iteration;
  s.samples = info.samples;
  auto state = s.store.replay().state();
  state.rng = info.replay_rng;
  s.store.replay().restore(state);
}

void Trainer::train(bool resume, const std::function<void(const IterationMetrics&)>& on_iteration) {
  Impl& s = *impl_;
  DataParallel& ranks = *s.replicas;
  const bool root = ranks.is_root();  // rank 0 alone writes into the run folder
  const auto checkpoint = s.run_dir / "checkpoint.pt";
  const auto log_path = s.run_dir / "metrics.jsonl";
  double elapsed = 0;  // of the run before this process
  // A run stopped before its first checkpoint has nothing to resume: it starts again, so a job
  // that is always launched with --resume (a preemptible queue) needs no special first launch.
  // Rank 0 decides for every rank; each then reads the same checkpoint.
  const bool found = resume && std::filesystem::exists(checkpoint);
  if (resume && !found && root)
    spdlog::warn("--resume: no checkpoint at {} yet; starting the run from iteration 0", checkpoint.string());
  resume = ranks.any(root && found);
  if (resume && !found)
    throw std::runtime_error(fmt::format(
        "rank {}: --resume: rank 0 resumes from {}, which this rank cannot read: every rank needs the run "
        "folder (a shared filesystem, or a copy at the same path)", ranks.rank(), checkpoint.string()));
  if (root) std::filesystem::create_directories(s.run_dir);
  if (resume) {
    const std::string changed = split_keys_differing(s.config, checkpoint_config(checkpoint));
    if (!changed.empty())
      throw std::invalid_argument(fmt::format(
          "--resume: this configuration splits the images otherwise than the run in {} did ({}; the checkpoint's "
          "value in parentheses): images it held out could be trained on. Set them as the checkpoint has them, or "
          "train into a new folder", s.run_dir.string(), changed));
    load_checkpoint(checkpoint);
    if (root) {
      const nlohmann::json last = trim_metrics_log(log_path, s.iteration);  // the log matches the checkpoint
      if (last.is_object()) elapsed = last.value("time/elapsed_s", 0.0);
      s.validation = validation_progress(log_path);
      // A new best's checkpoint is written before best_policy.pt, so a kill between the two
      // leaves best_policy.pt one best behind the log: this checkpoint's weights are that best's.
      if (!s.validation_set.empty() && s.validation.best_iteration == s.iteration)
        save_policy(s.run_dir / "best_policy.pt");
      spdlog::info("resumed {} at iteration {}", checkpoint.string(), s.iteration);
    }
    elapsed = ranks.sum(root ? elapsed : 0.0);
  } else if (root) {
    remove_previous_run(s.run_dir);
    std::ofstream(log_path, std::ios::trunc);
  }
  std::optional<std::ofstream> log;
  if (root) {
    write_file_atomically(s.run_dir / "config.toml", to_toml(s.config));
    log.emplace(log_path, std::ios::app);
  }
  const auto start = Clock::now();
  const double budget_s = 60 * s.config.run.minutes;
  if (budget_s > 0 && elapsed >= budget_s) {
    spdlog::info("run.minutes = {}: the run has spent them ({:.1f} min); nothing to do", s.config.run.minutes,
                 elapsed / 60);
    return;
  }
  const int patience = s.config.run.patience;
  if (ranks.any(root && patience > 0 && s.validation.since_best >= patience)) {
    if (root)
      spdlog::info("run.patience = {}: the logged evaluations since iteration {}'s best validation score are that "
                   "many already (the run stopped early); nothing to do (raise run.patience to go on)", patience,
                   s.validation.best_iteration);
    return;
  }
  bool out_of_time = false;
  while (s.iteration < s.config.run.iterations) {
    IterationMetrics m = s.iterate();
    m.elapsed_s = elapsed + since(start);
    // Out of time: this iteration is the run's last, so it is evaluated and checkpointed as the
    // last of run.iterations would be (on every rank once any is out of time).
    m.last = ranks.any(s.iteration == s.config.run.iterations || (budget_s > 0 && m.elapsed_s >= budget_s));
    out_of_time = m.last && s.iteration < s.config.run.iterations;
    if (m.last && !m.evaluated && s.config.run.eval_every > 0) s.evaluate(m);
    // Early stopping: rank 0's count of evaluations without a better validation score decides.
    if (m.evaluated && !s.validation_set.empty()) m.best = s.validation.add(m.heldout, s.iteration);
    const bool stop = root && patience > 0 && s.validation.since_best >= patience;
    if (!m.last && ranks.any(stop)) {
      m.last = true;
      if (root)
        spdlog::info("run.patience = {}: no better validation score in {} evaluation{} since iteration {}; "
                     "stopping at iteration {} (best_policy.pt is iteration {}'s)", patience, patience,
                     patience == 1 ? "" : "s", s.validation.best_iteration, s.iteration, s.validation.best_iteration);
    }
    if (root) {
      // In this order, so that a kill anywhere leaves files a resume can trust: the log line
      // first (a resume trims the log to its checkpoint), then the checkpoint (a new best's at
      // once), then best_policy.pt (a resume from a best's checkpoint writes it again).
      *log << to_json(m).dump() << '\n' << std::flush;
      if (s.iteration % s.config.run.checkpoint_every == 0 || m.last || m.best) {
        save_checkpoint(checkpoint);
        save_policy(s.run_dir / "policy.pt");
      }
      if (m.best) save_policy(s.run_dir / "best_policy.pt");
    }
    if (on_iteration) on_iteration(m);
    if (m.last) break;
  }
  if (out_of_time && root)
    spdlog::info("run.minutes = {}: stopped at iteration {} of {} ({:.1f} min)", s.config.run.minutes, s.iteration,
                 s.config.run.iterations, (elapsed + since(start)) / 60);
}

}  // namespace posefree
