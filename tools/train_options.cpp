#include "tools/train_options.h"

#include "tools/shipped_assets.h"

namespace posefree::cli {

TrainConfig config_of(const TrainOptions& o) {
  TrainConfig c = o.config.empty() ? TrainConfig{} : load_train_config(o.config);
  if (!o.split.empty()) c.run.split = o.split;
  if (o.iterations > 0) c.run.iterations = o.iterations;
  if (o.minutes > 0) c.run.minutes = o.minutes;
  validate(c);
  return c;
}

void add_common_options(CLI::App* cmd, TrainOptions& o) {
  cmd->add_option("--config", o.config,
                  "TOML configuration, or a shipped one by name (demo_train, ape_box, lmo_box, ...: assets/ and "
                  "assets/policies/) (default: built-in CPU defaults; see train/config.h)")
      ->transform(shipped_file({"", "policies"}, ".toml"));
  cmd->add_option("--dataset", o.dataset, "BOP dataset folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o.split, "Split folder (overrides run.split)");
  cmd->add_option("--out", o.out, "Run folder")->capture_default_str();
  cmd->add_option("--device", o.device, "Vulkan device index or name");
}

}  // namespace posefree::cli
