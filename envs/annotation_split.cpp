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

// The hashed rule's held-out images (it leaves no image out).
std::set<ImageKey> hashed_test_images(const std::set<ImageKey>& images, const SplitRule& rule) {
  std::vector<std::pair<uint64_t, ImageKey>> ranked;  // images in a seeded pseudo-random order
  for (const ImageKey& key : images) {
    const uint64_t id = (uint64_t(uint32_t(key.first)) << 32) | uint32_t(key.second);
    // splitmix64 (mix_seed): the same order on every platform, which std::shuffle's use of a
    // generator is not.
    ranked.emplace_back(mix_seed(rule.seed ^ mix_seed(id, 0), 0), key);
  }
  std::sort(ranked.begin(), ranked.end());  // ties (vanishingly rare) broken by the key
  std::set<ImageKey> test;
  for (size_t i = 0; i < share(rule.test_fraction, ranked.size()); ++i) test.insert(ranked[i].second);
  return test;
}

}  // namespace

Holdout parse_holdout(const std::string& name) {
  if (name == "block") return Holdout::kBlock;
  if (name == "hashed") return Holdout::kHashed;
  throw std::invalid_argument("unknown holdout '" + name + "' (expected \"block\" or \"hashed\")");
}

std::string to_string(Holdout holdout) { return holdout == Holdout::kBlock ? "block" : "hashed"; }

Split split_annotations(const std::vector<const BopAnnotation*>& annotations, const SplitRule& rule) {
  require(rule.test_fraction >= 0 && rule.test_fraction <= 1,
          fmt::format("test_fraction must be in [0, 1], got {}", rule.test_fraction));
  require(rule.gap_fraction >= 0 && rule.gap_fraction <= 1,
          fmt::format("gap_fraction must be in [0, 1], got {}", rule.gap_fraction));
  std::set<ImageKey> images;
  for (const BopAnnotation* a : annotations) images.insert({a->scene_id, a->im_id});

  std::set<ImageKey> test, left_out;
  if (rule.holdout == Holdout::kHashed) {
    test = hashed_test_images(images, rule);
  } else {
    std::map<int, std::vector<int>> scenes;  // scene id -> its image ids, ascending (set order)
    for (const auto& [scene, im] : images) scenes[scene].push_back(im);
    for (const auto& [scene, ids] : scenes) {
      const size_t n = ids.size(), n_test = share(rule.test_fraction, n);
      const size_t n_gap = std::min(share(rule.gap_fraction, n), n - n_test);
      for (size_t i = n - n_test; i < n; ++i) test.insert({scene, ids[i]});
      for (size_t i = n - n_test - n_gap; i < n - n_test; ++i) left_out.insert({scene, ids[i]});
    }
  }
  Split split;
  for (const BopAnnotation* a : annotations) {
    const ImageKey key{a->scene_id, a->im_id};
    if (test.contains(key)) split.test.push_back(a);
    else if (!left_out.contains(key)) split.train.push_back(a);
  }
  return split;
}

}  // namespace posefree
