// Data-parallel ranks of the commands that have them (posefree train, bench train, refine): the
// device of each, whose logs are shown, and the start of ranks on this machine with --nproc
// (docs/distributed.md).
#pragma once

#include <string>
#include <vector>

#include "train/distributed_config.h"

namespace posefree::cli {

// The Vulkan device of a rank: --device or POSEFREE_DEVICE when given; with several ranks on a
// machine of several GPUs, GPU LOCAL_RANK modulo their number; else the default choice.
std::string device_of_rank(const std::string& device, const DistributedConfig& distributed);
// Ranks other than 0 log warnings only: one rank tells the run's story.
void quiet_unless_root(const DistributedConfig& distributed);

// This process's command line without the options `drop` name (each with all its values: the
// tokens up to the next option) and with `add` appended: the command each rank runs.
std::vector<std::string> rank_command(const std::vector<std::string>& drop, const std::vector<std::string>& add = {});

// Runs `argv` as `nproc` ranks on this machine and waits for them; throws std::runtime_error
// naming each rank that failed, with `hint` (what to do next).
void launch_ranks(const std::vector<std::string>& argv, int nproc, const std::string& what, const std::string& hint);

// `posefree COMMAND --nproc N` (N > 1): runs this command line without --nproc as N ranks on this
// machine (rank 0 writing `out`) and waits for them. Throws std::invalid_argument inside a
// launched rank (WORLD_SIZE set: torchrun, srun), and launch_ranks' error naming `hint`.
void launch_local_ranks(const std::string& command, int nproc, const DistributedConfig& distributed,
                        const std::string& out, const std::string& hint);

}  // namespace posefree::cli
