// What posefree train and posefree bench train share: their options and the configuration they
// make of them.
#pragma once

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "train/config.h"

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

}  // namespace posefree::cli
