#include "envs/annotation_split.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "engine/text.h"
#include "envs/episode_source.h"

namespace posefree {
namespace {

using ImageKey = std::pair<int, int>;  // (scene_id, im_id)

size_t share(double fraction, size_t n) { return size_t(std::llround(fraction * double(n))); }

// The hashed rule's images in a seeded pseudo-random order.
std::vector<ImageKey> hashed_order(const std::set<ImageKey>& images, uint64_t seed) {
  std::vector<std::pair<uint64_t, ImageKey>> ranked;
  for (const ImageKey& key : images) {
    const uint64_t id = (uint64_t(uint32_t(key.first)) << 32) | uint32_t(key.second);
    // splitmix64 (mix_seed): the same order on every platform, which std::shuffle's use of a
    // generator is not.
    ranked.emplace_back(mix_seed(seed ^ mix_seed(id, 0), 0), key);
  }
  std::sort(ranked.begin(), ranked.end());  // ties (vanishingly rare) broken by the key
  std::vector<ImageKey> order;
  for (const auto& [rank, key] : ranked) order.push_back(key);
  return order;
}

}  // namespace

Holdout parse_holdout(const std::string& name) {
  if (name == "block") return Holdout::kBlock;
  if (name == "hashed") return Holdout::kHashed;
  throw std::invalid_argument("unknown holdout '" + name + "' (expected \"block\" or \"hashed\")");
}

std::string to_string(Holdout holdout) { return holdout == Holdout::kBlock ? "block" : "hashed"; }

Split split_annotations(const std::vector<const BopAnnotation*>& annotations, const SplitRule& rule) {
  const auto fraction = [](double value, const char* name) {
    require(value >= 0 && value <= 1, fmt::format("{} must be in [0, 1], got {}", name, value));
  };
  fraction(rule.test_fraction, "test_fraction");
  fraction(rule.gap_fraction, "gap_fraction");
  fraction(rule.validation_fraction, "validation_fraction");
  std::set<ImageKey> images;
  for (const BopAnnotation* a : annotations) images.insert({a->scene_id, a->im_id});

  std::set<ImageKey> test, validation, left_out;
  if (rule.holdout == Holdout::kHashed) {
    const std::vector<ImageKey> order = hashed_order(images, rule.seed);
    const size_t n_test = share(rule.test_fraction, order.size());
    const size_t n_validation = std::min(share(rule.validation_fraction, order.size()), order.size() - n_test);
    test.insert(order.begin(), order.begin() + long(n_test));
    validation.insert(order.begin() + long(n_test), order.begin() + long(n_test + n_validation));
  } else {
    std::map<int, std::vector<int>> scenes;  // scene id -> its image ids, ascending (set order)
    for (const auto& [scene, im] : images) scenes[scene].push_back(im);
    for (const auto& [scene, ids] : scenes) {
      // Blocks taken from the end of the scene's images, each at most what is left; the
      // gap before the validation block only where the scene has one.
      size_t end = ids.size();
      const auto take = [&](double share_of_scene, std::set<ImageKey>& into) {
        const size_t n = std::min(share(share_of_scene, ids.size()), end);
        for (size_t i = end - n; i < end; ++i) into.insert({scene, ids[i]});
        end -= n;
        return n;
      };
      take(rule.test_fraction, test);
      take(rule.gap_fraction, left_out);
      if (take(rule.validation_fraction, validation) > 0) take(rule.gap_fraction, left_out);
    }
  }
  Split split;
  for (const BopAnnotation* a : annotations) {
    const ImageKey key{a->scene_id, a->im_id};
    if (test.contains(key)) split.test.push_back(a);
    else if (validation.contains(key)) split.validation.push_back(a);
    else if (!left_out.contains(key)) split.train.push_back(a);
  }
  return split;
}

}  // namespace posefree
