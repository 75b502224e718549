// Which of a dataset's annotations a run trains on and which it holds out, always by whole
// images. The default holds out a contiguous block: the last images of each scene in image
// order, with a gap of images used for neither before it. Neighbouring frames of a video are
// near-duplicates, so a split that scatters held-out images among the training images leaks and
// overstates how well a policy does on frames it never saw (docs/training.md, "Held-out frames").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "envs/bop_dataset.h"

namespace posefree {

enum class Holdout {
  kBlock,   // per scene, the last test_fraction of its images (by im_id), after a gap
  kHashed,  // test_fraction of all images, chosen by a hash of the seed and the image ids
};
Holdout parse_holdout(const std::string& name);  // "block" | "hashed"
std::string to_string(Holdout holdout);

struct SplitRule {
  double test_fraction = 0.3;  // share of the images held out, in [0, 1]
  Holdout holdout = Holdout::kBlock;
  // kBlock: share of each scene's images, just before its held-out block, used for neither
  // training nor evaluation, so that no training frame is a neighbour of a held-out frame.
  double gap_fraction = 0.05;
  uint64_t seed = 0;  // kHashed only
};

struct Split {
  std::vector<const BopAnnotation*> train, test;  // each in the input's order
};

// Splits by image. kBlock: per scene, round(test_fraction * n) of its n images with the largest
// ids go to `test`, the round(gap_fraction * n) images before them to neither list, the rest to
// `train`. kHashed: round(test_fraction * number of distinct images) images, chosen by a hash of
// the seed and the image ids, go to `test`. Either depends only on the rule and the set of
// annotations, on any platform. Throws std::invalid_argument unless both fractions are in [0, 1].
Split split_annotations(const std::vector<const BopAnnotation*>& annotations, const SplitRule& rule);

}  // namespace posefree
