#include "train/rank_group.h"

#include <algorithm>
#include <stdexcept>

#include "train/distributed.h"

namespace posefree {

RankGroup::RankGroup(DistributedConfig config, std::chrono::milliseconds wait)
    : rank_(config.rank), world_size_(config.world_size) {
  if (world_size_ == 1) return;
  config.timeout = std::max(config.timeout, wait);
  group_ = std::make_unique<DataParallel>(config);
}

RankGroup::~RankGroup() = default;

void RankGroup::barrier(const std::string& what) {
  if (!group_) return;
  try {
    group_->sum(0.0);
  } catch (const std::exception& e) {
    throw std::runtime_error(what + ": " + e.what());
  }
}

}  // namespace posefree
