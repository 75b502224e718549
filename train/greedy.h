// The greedy policy over a fixed list of starts, in one batched environment: the held-out
// evaluation of training and the policy refiner. LibTorch: include only from train/*.cpp.
#pragma once

#include <functional>
#include <span>
#include <vector>

#include "envs/batch_env.h"
#include "envs/object_meshes.h"
#include "train/config.h"
#include "train/policy.h"

namespace posefree {

struct GreedyRun {
  std::vector<Pose> final_pose;
  std::vector<double> iou_initial, iou_final;
  std::vector<std::vector<Pose>> trajectory;  // steps + 1 poses each (the last repeated after the end)
  std::vector<std::vector<double>> iou_trajectory;  // the reward frame's IoU of each of those poses
  std::vector<int> steps;                     // steps taken (fewer than asked once IoU_thr is reached)
};

// Steps every start with the policy's most likely action for `steps` steps (or until IoU_thr),
// in batches of up to 64 episodes. The environment is config.env with `box`; progress(done, n).
GreedyRun run_greedy(vulkan::Context& ctx, const BopDataset& dataset, const ObjectMeshes& meshes,
                     const TrainConfig& config, PolicyNet& net, std::span<const EpisodeStart> starts,
                     int steps, BoxSource box, const std::function<void(int, int)>& progress = {});

}  // namespace posefree
