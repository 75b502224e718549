#include "envs/search_refiner.h"

#include <stdexcept>

namespace posefree {

std::vector<SearchResult> refine_by_search(vulkan::Context& ctx, std::span<const Mesh> meshes,
                                           std::span<const SearchEpisode> episodes,
                                           const SearchConfig& config,
                                           const SearchProgress& progress) {
  if (config.steps < 0) throw std::invalid_argument("search refiner: steps must be >= 0");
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
  for (size_t i = 0; i < episodes.size(); ++i) {
    results[i].renders = 1;
    results[i].pose = episodes[i].initial;
    results[i].iou_initial = current[i].iou();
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
      // Standing still earns the centring and goal terms of the current pose and no IoU change.
      double best = compute_reward(current[i], current[i], target_centroid, config.reward).total;
      int best_c = -1;
      for (size_t c = 0; c < candidates.size(); ++c) {
        const MaskStats& s = scores[k * candidates.size() + c].stats;
        const double r = compute_reward(current[i], s, target_centroid, config.reward).total;
        if (r > best + 1e-12) best = r, best_c = int(c);
      }
      if (best_c >= 0) {
        results[i].pose = requests[k * candidates.size() + best_c].pose;
        current[i] = scores[k * candidates.size() + best_c].stats;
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
  for (size_t i = 0; i < results.size(); ++i) results[i].iou = current[i].iou();
  return results;
}

}  // namespace posefree
