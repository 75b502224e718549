// Where a rank of a data-parallel run is (train/distributed.h), and how it learns that from
// torchrun's environment variables. No LibTorch: the tools and train/trainer.h include it.
#pragma once

#include <chrono>
#include <string>

namespace posefree {

struct DistributedConfig {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;  // rank within this machine: which Vulkan device a rank takes
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  // Longest wait for the rendezvous and for any collective; past it, or as soon as a peer's
  // connection closes (a rank died), the waiting rank throws instead of hanging.
  std::chrono::milliseconds timeout{60'000};
};

// torchrun's variables, which Slurm (srun) or a Kubernetes job can set as well: RANK,
// WORLD_SIZE, LOCAL_RANK (default RANK), MASTER_ADDR (default 127.0.0.1), MASTER_PORT (default
// 29500). Without WORLD_SIZE: one rank. Throws std::invalid_argument naming a variable that is
// not a number or out of range (RANK outside [0, WORLD_SIZE), a port outside 1-65535).
DistributedConfig distributed_config_from_environment();

}  // namespace posefree
