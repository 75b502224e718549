// What posefree train and posefree bench train share: their options, the configuration they make
// of them, and the start of local data-parallel ranks (docs/distributed.md).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "train/config.h"
#include "train/distributed_config.h"

namespace posefree::cli {

struct TrainOptions {
  std::filesystem::path config, dataset, out = "out/train";
  std::string split;   // overrides the config's run.split when set
  int iterations = 0;  // overrides run.iterations when given (positive: CLI::PositiveNumber)
  double minutes = 0;  // overrides run.minutes when given
  bool resume = false;
  std::string device;
  int nproc = 1;  // local ranks to start
};

// The run's configuration: --config's file (or the defaults) with the command line's overrides,
// validated.
TrainConfig config_of(const TrainOptions& o);

// --config, --dataset, --split, --out and --device.
void add_common_options(CLI::App* cmd, TrainOptions& o);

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

}  // namespace posefree::cli
