#include "envs/episode_source.h"

#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>
#include <tuple>

#include <fmt/format.h>
#include <glm/gtx/norm.hpp>
#include <spdlog/spdlog.h>

namespace posefree {

uint64_t mix_seed(uint64_t seed, uint64_t index) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (index + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

EpisodeSource EpisodeSource::noisy_ground_truth(std::vector<const BopAnnotation*> annotations,
                                                const InitNoiseConfig& noise, double min_scale,
                                                std::vector<const BopAnnotation*> extra, double extra_share) {
  if (annotations.empty())
    throw std::invalid_argument("episode source: no annotations to draw episodes from (check the "
                                "dataset's objects and the visibility filter)");
  if (!(min_scale > 0 && min_scale <= 1))
    throw std::invalid_argument(fmt::format("episode source: noise min_scale {} is not in (0, 1]", min_scale));
  if (!(extra_share >= 0 && extra_share <= 1))
    throw std::invalid_argument(fmt::format("episode source: extra share {} is not in [0, 1]", extra_share));
  for (const auto* pool : {&annotations, &extra})
    for (const BopAnnotation* a : *pool)
      if (!a->has_ground_truth)
        throw std::invalid_argument(fmt::format(
            "episode source: scene {} image {} object {} has no ground truth to start episodes around "
            "(training needs a dataset with scene_gt.json)", a->scene_id, a->im_id, a->obj_id));
  EpisodeSource s;
  s.random_ = true;
  s.annotations_ = std::move(annotations);
  s.extra_ = std::move(extra);
  s.extra_share_ = s.extra_.empty() ? 0.0 : extra_share;
  s.noise_ = noise;
  s.min_scale_ = min_scale;
  return s;
}

EpisodeSource EpisodeSource::fixed(std::vector<EpisodeStart> starts) {
  for (size_t i = 0; i < starts.size(); ++i)
    if (!starts[i].annotation || !is_valid_pose(starts[i].initial))
      throw std::invalid_argument(fmt::format(
          "episode source: start {} has {}", i,
          starts[i].annotation ? "an initial pose that is not a finite rigid transform" : "no annotation"));
  EpisodeSource s;
  s.starts_ = std::move(starts);
  return s;
}

std::optional<EpisodeStart> EpisodeSource::next(std::mt19937_64& rng) {
  if (!random_) {
    if (position_ == starts_.size()) return std::nullopt;
    return starts_[position_++];
  }
  const bool from_extra = !extra_.empty() && std::bernoulli_distribution(extra_share_)(rng);
  const auto& pool = from_extra ? extra_ : annotations_;
  std::uniform_int_distribution<size_t> pick(0, pool.size() - 1);
  const BopAnnotation* a = pool[pick(rng)];
  if (min_scale_ == 1.0) return EpisodeStart{a, perturb_pose(a->pose, noise_, rng)};
  const double u = std::uniform_real_distribution<double>(min_scale_, 1.0)(rng);
  InitNoiseConfig scaled = noise_;
  scaled.rotation_sd_deg *= u;
  scaled.translation_sd_mm *= u;
  return EpisodeStart{a, perturb_pose(a->pose, scaled, rng)};
}

std::vector<EpisodeStart> noisy_starts(std::span<const BopAnnotation* const> annotations,
                                       const InitNoiseConfig& noise, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<EpisodeStart> starts;
  for (const BopAnnotation* a : annotations) {
    if (!a->has_ground_truth)
      throw std::invalid_argument(fmt::format(
          "initial poses: scene {} image {} object {} has no ground truth to add noise to (give the "
          "initial poses as a results file instead)", a->scene_id, a->im_id, a->obj_id));
    starts.push_back({a, perturb_pose(a->pose, noise, rng)});
  }
  return starts;
}

std::vector<EpisodeStart> starts_at_estimates(std::span<const BopAnnotation* const> annotations) {
  std::vector<EpisodeStart> starts;
  for (const BopAnnotation* a : annotations) starts.push_back({a, a->pose});
  return starts;
}

std::vector<EpisodeStart> starts_from_results(std::span<const BopAnnotation* const> annotations,
                                              std::span<const BopResult> results, Estimates estimates) {
  using Key = std::tuple<int, int, int>;
  std::map<Key, std::vector<const BopAnnotation*>> instances;
  std::set<int> objects;
  for (const BopAnnotation* a : annotations) {
    instances[{a->scene_id, a->im_id, a->obj_id}].push_back(a);
    objects.insert(a->obj_id);
  }
  // Each image and object's results, highest score first (file order among equal scores).
  std::map<Key, std::vector<size_t>> by_key;
  for (size_t i = 0; i < results.size(); ++i) {
    const BopResult& r = results[i];
    if (!objects.count(r.obj_id)) continue;
    const Key key{r.scene_id, r.im_id, r.obj_id};
    if (!instances.count(key))
      throw BopResultsError(fmt::format(
          "results line {}: scene {} image {} has no annotation of object {} in the dataset (after "
          "its filters): the results and the dataset do not match", r.line, r.scene_id, r.im_id, r.obj_id));
    by_key[key].push_back(i);
  }
  std::vector<const BopAnnotation*> matched(results.size(), nullptr);
  size_t dropped = 0;
  for (auto& [key, order] : by_key) {
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return results[a].score > results[b].score; });
    const std::vector<const BopAnnotation*>& candidates = instances.at(key);
    if (estimates == Estimates::top_by_score && order.size() > candidates.size()) {
      dropped += order.size() - candidates.size();
      order.resize(candidates.size());
    }
    std::set<const BopAnnotation*> taken;
    for (size_t i : order) {
      const bool all_taken = taken.size() == candidates.size();
      const BopAnnotation* best = nullptr;
      for (const BopAnnotation* a : candidates) {
        if (!all_taken && taken.count(a)) continue;
        if (!best || glm::distance2(a->pose.t, results[i].pose.t) < glm::distance2(best->pose.t, results[i].pose.t))
          best = a;
      }
      taken.insert(best);
      matched[i] = best;
    }
  }
  if (dropped > 0)
    spdlog::warn("results: {} estimates beyond the number of instances of their object in their image are not "
                 "counted (BOP: the highest scores count)", dropped);
  std::vector<EpisodeStart> starts;
  for (size_t i = 0; i < results.size(); ++i)
    if (matched[i]) starts.push_back({matched[i], results[i].pose});
  return starts;
}

}  // namespace posefree
