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
  // Share of the images set aside to choose among a run's policies (early stopping), never
  // trained on and apart from the held-out ones. kBlock: per scene, a block just before the
  // held-out block's gap, with a gap of gap_fraction before it too. kHashed: the images ranked
  // next after the held-out ones. 0: none.
  double validation_fraction = 0;
  uint64_t seed = 0;  // kHashed only
};

struct Split {
  std::vector<const BopAnnotation*> train, validation, test;  // each in the input's order
};

// Splits by image. kBlock: per scene of n images in id order, from the last: round(test_fraction
// * n) to `test`, round(gap_fraction * n) to no list, then (with a validation block)
// round(validation_fraction * n) to `validation` and, when that is not 0, another
// round(gap_fraction * n) to no list,
// the rest to `train`. kHashed: of the images ranked by a hash of the seed and the image ids,
// the first round(test_fraction * m) go to `test`, the next round(validation_fraction * m) to
// `validation`, the rest to `train`. Either depends only on the rule and the set of annotations,
// on any platform. Throws std::invalid_argument unless every fraction is in [0, 1].
Split split_annotations(const std::vector<const BopAnnotation*>& annotations, const SplitRule& rule);

}  // namespace posefree
