#include "tools/rank_launch.h"

#include <cctype>
#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "engine/vk/context.h"
#include "train/local_ranks.h"

namespace posefree::cli {

std::string device_of_rank(const std::string& device, const DistributedConfig& distributed) {
  if (!device.empty() || distributed.world_size == 1 || std::getenv("POSEFREE_DEVICE")) return device;
  std::vector<uint32_t> gpus;
  for (const auto& info : vulkan::list_devices())
    if (info.type == "discrete" || info.type == "integrated") gpus.push_back(info.index);
  return gpus.empty() ? std::string() : std::to_string(gpus[size_t(distributed.local_rank) % gpus.size()]);
}

void quiet_unless_root(const DistributedConfig& distributed) {
  if (distributed.rank != 0) spdlog::set_level(spdlog::level::warn);
}

std::vector<std::string> rank_command(const std::vector<std::string>& drop, const std::vector<std::string>& add) {
  const auto is_option = [](const std::string& s) { return s.size() > 1 && s[0] == '-' && !std::isdigit(static_cast<unsigned char>(s[1])); };
  const auto dropped = [&](const std::string& s) {
    for (const std::string& d : drop)
      if (s == d || s.rfind(d + "=", 0) == 0) return true;
    return false;
  };
  const std::vector<std::string> own = own_command_line();
  std::vector<std::string> argv;
  for (size_t i = 0; i < own.size(); ++i) {
    if (i == 0 || !dropped(own[i])) {
      argv.push_back(own[i]);
      continue;
    }
    if (own[i].find('=') == std::string::npos)
      while (i + 1 < own.size() && !is_option(own[i + 1])) ++i;  // its values
  }
  argv.insert(argv.end(), add.begin(), add.end());
  return argv;
}

void launch_ranks(const std::vector<std::string>& argv, int nproc, const std::string& what, const std::string& hint) {
  const RankExits exits = run_local_ranks(argv, nproc);
  std::vector<std::string> failed;
  for (size_t r = 0; r < exits.codes.size(); ++r)
    if (exits.codes[r] != 0)
      failed.push_back(fmt::format("rank {} exited with status {}{}", r, exits.codes[r],
                                   exits.codes[r] > 128 ? fmt::format(" (signal {})", exits.codes[r] - 128) : ""));
  if (!failed.empty())
    throw std::runtime_error(fmt::format("{}: {} (their errors are above{})", what, fmt::join(failed, ", "), hint));
}

void launch_local_ranks(const std::string& command, int nproc, const DistributedConfig& distributed,
                        const std::string& out, const std::string& hint) {
  if (distributed.world_size > 1)
    throw std::invalid_argument(fmt::format("{}: --nproc starts ranks itself; it cannot run inside a launched rank "
                                            "(WORLD_SIZE is set): drop --nproc under torchrun or srun", command));
  spdlog::info("starting {} ranks on this machine (rank 0 writes {})", nproc, out);
  launch_ranks(rank_command({"--nproc"}), nproc, fmt::format("{} --nproc {}", command, nproc), hint);
}

}  // namespace posefree::cli
