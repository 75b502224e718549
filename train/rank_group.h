// The ranks of a launched run (torchrun's variables, or `--nproc`) meeting at barriers, for
// commands that split their work over ranks without exchanging tensors (posefree refine). No
// LibTorch in this header: train/distributed.h's DataParallel does the meeting.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "train/distributed_config.h"

namespace posefree {

class DataParallel;

class RankGroup {
 public:
  // Meets the other ranks. `wait` is the longest any rank waits at barrier() for the slowest
  // (a rank that dies closes its connection, and the others throw at once instead).
  RankGroup(DistributedConfig config, std::chrono::milliseconds wait);
  ~RankGroup();
  RankGroup(const RankGroup&) = delete;
  RankGroup& operator=(const RankGroup&) = delete;

  int rank() const { return rank_; }
  int world_size() const { return world_size_; }
  bool is_root() const { return rank_ == 0; }
  // Returns once every rank has called it. Throws std::runtime_error starting with `what` when
  // a rank is gone or the wait runs out.
  void barrier(const std::string& what);

 private:
  int rank_ = 0, world_size_ = 1;
  std::unique_ptr<DataParallel> group_;  // null for one rank
};

}  // namespace posefree
