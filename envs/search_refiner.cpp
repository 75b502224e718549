#include "envs/search_refiner.h"

#include <cmath>
#include <stdexcept>

#include "envs/pose_metrics.h"

namespace posefree {

double search_score(const MaskStats& s, SearchScore score, double outside_weight) {
  if (score == SearchScore::kReward) return s.iou();
  if (s.target_area == 0) return 0.0;
  // union = |R \ I| + |T| - |R & T| (the ignore region never holds target pixels), so the
  // rendered pixels outside both are union - |T|.
  const double outside = double(s.union_area) - double(s.target_area);
  return (double(s.intersection) - outside_weight * outside) / double(s.target_area);
}

double StartPrior::cost(const Pose& pose, const Pose& start, const Intrinsics& K) const {
  if (per_degree == 0 && per_pixel == 0 && per_depth_percent == 0) return 0.0;
  const double degrees = rotation_error_deg(pose.R, start.R);
  const double pixels = glm::distance(project(K, pose.t), project(K, start.t));
  const double depth_percent = 100.0 * std::abs(std::log(pose.t.z / start.t.z));
  return per_degree * degrees + per_pixel * pixels + per_depth_percent * depth_percent;
}

std::vector<SearchResult> refine_by_search(vulkan::Context& ctx, std::span<const Mesh> meshes,
                                           std::span<const SearchEpisode> episodes,
                                           const SearchConfig& config,
                                           const SearchProgress& progress) {
  if (config.steps < 0) throw std::invalid_argument("search refiner: steps must be >= 0");
  if (!(config.outside_weight >= 0) || !std::isfinite(config.outside_weight))
    throw std::invalid_argument("search refiner: outside_weight must be finite and >= 0");
  const StartPrior& prior = config.prior;
  if (!(prior.per_degree >= 0 && prior.per_pixel >= 0 && prior.per_depth_percent >= 0) ||
      !std::isfinite(prior.per_degree + prior.per_pixel + prior.per_depth_percent))
    throw std::invalid_argument("search refiner: the start prior's weights must be finite and >= 0");
  const auto value = [&](const MaskStats& s) { return search_score(s, config.score, config.outside_weight); };
  std::vector<SearchResult> results(episodes.size());
  if (episodes.empty()) return results;
  const GpuMeshTable table(ctx, meshes);
  std::vector<Bounds> bounds;
  for (const Mesh& m : meshes) bounds.push_back(mesh_bounds(m));
  MaskScorer scorer(ctx, table, std::move(bounds), config.frame, int(episodes.size()));

  std::vector<TargetRequest> targets;
  std::vector<ScoreRequest> initial;
  for (size_t i = 0; i < episodes.size(); ++i) {
    TargetRequest t = episodes[i].target;
    t.slot = int(i);
    targets.push_back(t);
    initial.push_back({int(i), episodes[i].initial});
  }
  scorer.set_targets(targets);
  std::vector<MaskStats> current;
  for (const FrameScore& s : scorer.score(initial)) current.push_back(s.stats);
  std::vector<double> current_cost(episodes.size(), 0.0);  // the prior's, at the start 0
  for (size_t i = 0; i < episodes.size(); ++i) {
    results[i].renders = 1;
    results[i].pose = episodes[i].initial;
    results[i].iou_initial = current[i].iou();
    results[i].score_initial = value(current[i]);
    results[i].trajectory.push_back(episodes[i].initial);
  }

  const auto candidates = discrete_candidates(config.joint);
  std::vector<int> moving(episodes.size());
  for (size_t i = 0; i < moving.size(); ++i) moving[i] = int(i);
  std::vector<ScoreRequest> requests;
  for (int step = 1; step <= config.steps; ++step) {
    if (progress) progress(step - 1, config.steps, int(moving.size()));
    requests.clear();
    for (int i : moving) {
      const Intrinsics& K = scorer.target(i).K_full;
      results[i].renders += int64_t(candidates.size());
      for (auto [r, t] : candidates)
        requests.push_back({i, apply_delta(results[i].pose, discrete_delta(r, t, config.actions, K.fx, K.fy))});
    }
    const auto scores = scorer.score(requests);
    std::vector<int> still_moving;
    for (size_t k = 0; k < moving.size(); ++k) {
      const int i = moving[k];
      const auto& target_centroid = scorer.target(i).centroid;
      // kReward: standing still earns the centring and goal terms of the current pose and no IoU
      // change. kVisibleCoverage: a candidate must raise the score.
      const auto gain = [&](const MaskStats& s, double cost) {
        return (config.score == SearchScore::kReward
                    ? compute_reward(current[i], s, target_centroid, config.reward).total
                    : value(s)) - cost;
      };
      const Intrinsics& K = scorer.target(i).K_full;
      double best = gain(current[i], current_cost[i]), best_cost = current_cost[i];
      int best_c = -1;
      for (size_t c = 0; c < candidates.size(); ++c) {
        const size_t n = k * candidates.size() + c;
        const double cost = prior.cost(requests[n].pose, episodes[i].initial, K);
        const double r = gain(scores[n].stats, cost);
        if (r > best + 1e-12) best = r, best_c = int(c), best_cost = cost;
      }
      if (best_c >= 0) {
        results[i].pose = requests[k * candidates.size() + best_c].pose;
        current[i] = scores[k * candidates.size() + best_c].stats;
        current_cost[i] = best_cost;
        ++results[i].steps;
        still_moving.push_back(i);
      }
    }
    moving = std::move(still_moving);
    for (SearchResult& r : results) r.trajectory.push_back(r.pose);
    if (moving.empty()) {
      for (int rest = step + 1; rest <= config.steps; ++rest)
        for (SearchResult& r : results) r.trajectory.push_back(r.pose);
      break;
    }
  }
  if (progress) progress(config.steps, config.steps, int(moving.size()));
  for (size_t i = 0; i < results.size(); ++i)
    results[i].iou = current[i].iou(), results[i].score = value(current[i]) - current_cost[i];
  return results;
}

}  // namespace posefree
