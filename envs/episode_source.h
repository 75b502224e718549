// Where the environment's episodes come from: which annotated object instance, and which initial
// pose. Training draws annotations at random and perturbs their ground truth with the paper's
// noise; evaluation walks a fixed list (e.g. another method's estimates from a BOP results file).
#pragma once

#include <memory>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "envs/bop_dataset.h"
#include "envs/bop_results.h"
#include "envs/pose_noise.h"

namespace posefree {

// Decorrelated seeds from one seed (splitmix64 of seed and index): per-episode generators of the
// environment, per-iteration seeds of the trainer.
uint64_t mix_seed(uint64_t seed, uint64_t index);

// A target the caller gives an episode in place of the environment's target source (e.g. a
// segmentation's detection): a full-image mask, and where the object may be hidden by something
// else (TargetRequest::ignore; empty: nowhere).
struct GivenTarget {
  std::vector<uint8_t> mask, ignore;  // width * height row-major bytes, nonzero inside
  int width = 0, height = 0;
  std::string name;                   // for messages, e.g. "scene 2 image 3 object 1 (detection 7)"
};

struct EpisodeStart {
  const BopAnnotation* annotation = nullptr;  // target object instance (its image, mask, GT)
  Pose initial;                               // the pose the episode starts from
  std::shared_ptr<const GivenTarget> given;   // empty: the environment's target source
};

class EpisodeSource {
 public:
  // Training: each episode an annotation drawn uniformly, starting at ground truth + noise.
  // With min_scale < 1 each episode first draws u ~ U[min_scale, 1] and scales every sd of
  // `noise` by u, so that some episodes start close to the ground truth (a curriculum; the
  // default 1 is the paper's noise for every episode, and draws nothing extra). With `extra`
  // annotations (e.g. synthetic images beside real ones), each episode comes from `extra` with
  // probability extra_share and from `annotations` otherwise, uniformly within each (no extra:
  // the same draws as without). Throws std::invalid_argument when `annotations` is empty,
  // min_scale is not in (0, 1] or extra_share not in [0, 1], or for an annotation without
  // ground truth.
  static EpisodeSource noisy_ground_truth(std::vector<const BopAnnotation*> annotations,
                                          const InitNoiseConfig& noise = {}, double min_scale = 1.0,
                                          std::vector<const BopAnnotation*> extra = {},
                                          double extra_share = 0.0);
  // Evaluation: the given starts, in order, each once; then none (the environment idles).
  static EpisodeSource fixed(std::vector<EpisodeStart> starts);

  // The next episode, drawn with `rng` (the resetting environment's own generator); empty when
  // a fixed list is used up.
  std::optional<EpisodeStart> next(std::mt19937_64& rng);
  // Starts left in a fixed list (0 for a random source, which never runs out).
  size_t remaining() const { return random_ ? 0 : starts_.size() - position_; }
  bool is_random() const { return random_; }

 private:
  bool random_ = false;
  std::vector<const BopAnnotation*> annotations_, extra_;
  double extra_share_ = 0;
  InitNoiseConfig noise_;
  double min_scale_ = 1.0;
  std::vector<EpisodeStart> starts_;
  size_t position_ = 0;
};

// Fixed starts at ground truth + noise, one per annotation, drawn from `seed`: the same
// perturbed poses for every method evaluated with that seed. Throws std::invalid_argument for
// an annotation without ground truth.
std::vector<EpisodeStart> noisy_starts(std::span<const BopAnnotation* const> annotations,
                                       const InitNoiseConfig& noise, uint64_t seed);

// Data without ground truth (BopDataset::open_estimates): each annotation is an estimate and
// starts at its own pose.
std::vector<EpisodeStart> starts_at_estimates(std::span<const BopAnnotation* const> annotations);

// Which estimates of an image and object become starts when a results file holds several.
enum class Estimates {
  all,           // every one (refine: each is refined, and the output's score is its final IoU)
  top_by_score,  // BOP's evaluation: the n highest-scoring, n = the image's instances of the object
};

// Fixed starts from a results file, in file order, one per kept result of a kept object, each
// matched to an annotation of its (scene_id, im_id, obj_id): in order of score, the nearest
// ground-truth translation among the instances no higher-scoring estimate took (among all once
// every instance is taken). Results for objects not in `annotations` are skipped; the ones
// top_by_score leaves out are counted in one warning. Throws BopResultsError naming the line
// for a result whose image has no annotation of that object.
std::vector<EpisodeStart> starts_from_results(std::span<const BopAnnotation* const> annotations,
                                              std::span<const BopResult> results,
                                              Estimates estimates = Estimates::all);

}  // namespace posefree
