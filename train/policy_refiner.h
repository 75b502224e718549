// Refinement with a trained policy (posefree refine --method policy): the greedy policy of a
// checkpoint steps every pose of a batch of episodes, all objects together. This header does not
// include LibTorch.
#pragma once

#include <filesystem>
#include <functional>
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

// The same result shape as the search refiner (iou = final IoU in the reward frame; trajectory
// step 0 = the start). Throws std::invalid_argument for an unreadable checkpoint, an object
// without a mesh, or a box source the checkpoint's state cannot use.
std::vector<SearchResult> refine_with_policy(vulkan::Context& ctx, const BopDataset& dataset,
                                             std::span<const EpisodeStart> starts,
                                             const std::filesystem::path& checkpoint,
                                             const PolicyRefineConfig& config,
                                             const std::function<void(int, int)>& progress = {});

// The training configuration stored in a checkpoint (its objects, split, state, network).
// Throws std::invalid_argument for a missing or unreadable checkpoint.
TrainConfig checkpoint_training_config(const std::filesystem::path& checkpoint);

}  // namespace posefree
