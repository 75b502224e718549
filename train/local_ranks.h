// Starting the ranks of a data-parallel run on this machine (posefree train --nproc N; the
// tests), as torchrun does: each a process of its own with torchrun's environment variables.
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace posefree {

struct RankExits {
  std::vector<int> codes;  // each rank's exit status; 128 + the signal when one killed it
  double seconds = 0;      // until the last exited
};

// Starts `world` processes of `argv` (argv[0]: the executable's path) with RANK and LOCAL_RANK
// 0..world-1, WORLD_SIZE, MASTER_ADDR=127.0.0.1 and MASTER_PORT (a free port, unless `port`)
// beside this process's environment and `extra_env` ("NAME=value"), and waits for all of them;
// past `deadline` it kills those still running. Throws std::runtime_error when a process cannot
// be started.
RankExits run_local_ranks(const std::vector<std::string>& argv, int world,
                          const std::vector<std::string>& extra_env = {}, std::optional<int> port = {},
                          std::optional<std::chrono::seconds> deadline = {});

// A TCP port of 127.0.0.1 nobody listens on now.
int free_local_port();

// This process's command line (/proc/self/cmdline), argv[0] replaced by /proc/self/exe.
std::vector<std::string> own_command_line();

}  // namespace posefree
