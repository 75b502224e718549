// Refinement with a trained policy (posefree refine --method policy): the greedy policy of a
// checkpoint steps every pose of a batch of episodes, all objects together. This header does not
// include LibTorch.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "envs/batch_env.h"
#include "envs/search_refiner.h"
#include "train/config.h"

namespace posefree {

// Which pose of its trajectory the policy refiner returns: the last (the policy's own answer), or
// the one whose render best overlaps the target mask (a test-time choice that needs the target
// mask, e.g. from a segmentation; it costs nothing: every step's IoU is computed anyway).
enum class PolicyKeep { kLast, kBestIou };

struct PolicyRefineConfig {
  int steps = 20;                             // at most this many (fewer when IoU_thr is reached)
  TargetSource target = TargetSource::kRender;
  // The state's box channel: the target mask's box (a 2D detection) or the initial pose's (the
  // paper's test time); a checkpoint trained with the mask target channel refuses kInitial (its
  // state has no box).
  BoxSource box = BoxSource::kTarget;
  std::string lod = "auto";                   // meshes drawn: engine/lod_fidelity.h's make_lod
  PolicyKeep keep = PolicyKeep::kLast;
};

// A trained policy ready to refine batches of episodes: the checkpoint and the meshes of the
// objects it will see are loaded once, however many batches follow.
class PolicyRefiner {
 public:
  // Throws std::invalid_argument for an unreadable checkpoint, an object without a mesh, or a
  // box source the checkpoint's state cannot use.
  PolicyRefiner(vulkan::Context& ctx, const BopDataset& dataset, std::span<const int> objects,
                const std::filesystem::path& checkpoint, const PolicyRefineConfig& config);
  ~PolicyRefiner();

  // The same result shape as the search refiner (iou = final IoU in the reward frame; trajectory
  // step 0 = the start). Every start's object must be one of the constructor's.
  // progress(done, n) as episodes finish.
  std::vector<SearchResult> refine(std::span<const EpisodeStart> starts,
                                   const std::function<void(int, int)>& progress = {}) const;

 private:
  struct State;  // the network and the meshes (LibTorch stays out of this header)
  std::unique_ptr<State> state_;
};

// The training configuration stored in a checkpoint (its objects, split, state, network).
// Throws std::invalid_argument for a missing or unreadable checkpoint.
TrainConfig checkpoint_training_config(const std::filesystem::path& checkpoint);

}  // namespace posefree
