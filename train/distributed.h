// Data-parallel training across processes and machines (docs/distributed.md): the ranks of a
// run meet through a c10d TCPStore that rank 0 serves, and exchange tensors over Gloo, LibTorch's
// own distributed engine (the one torch.distributed uses on CPUs). LibTorch: include only from
// train/*.cpp.
#pragma once

#include <memory>
#include <vector>

#include <torch/torch.h>

#include "train/distributed_config.h"

namespace posefree {

// One rank's view of the run's ranks. With world_size 1 every call is a cheap identity (no store,
// no sockets), so single-process training runs the same code. Every rank must make the same
// calls in the same order with parameters of the same shapes.
class DataParallel {
 public:
  // Meets the other ranks (rank 0 serves the store at master_addr:master_port). Throws
  // std::runtime_error naming the address when they do not all arrive within the timeout.
  explicit DataParallel(const DistributedConfig& config);
  ~DataParallel();
  DataParallel(const DataParallel&) = delete;
  DataParallel& operator=(const DataParallel&) = delete;

  int rank() const;
  int world_size() const;
  bool is_root() const { return rank() == 0; }

  // Replaces each parameter's gradient g by the ranks' weighted mean sum_r w_r g_r / sum_r w_r
  // (one all-reduce of all of them and the weight together; a parameter without a gradient
  // counts as zero and gets one). With w the samples a loss mean was taken over, that is the
  // gradient of the mean over all ranks' samples, as one process would take it; a rank with
  // nothing to learn from joins with w = 0. Call after backward() and before clipping and the
  // optimizer step: then every rank takes the same step. Throws when the weights sum to 0.
  void average_gradients(const std::vector<torch::Tensor>& parameters, double weight = 1.0);
  // Sets every rank's parameters to rank 0's: the start of a run, and after a resume.
  void broadcast_parameters(const std::vector<torch::Tensor>& parameters);
  // The largest difference between two ranks' values of any parameter (0: the replicas agree).
  double max_abs_difference(const std::vector<torch::Tensor>& parameters);
  // The sum of `value` over the ranks (e.g. the samples of an iteration).
  double sum(double value);
  // True on every rank when `own` is true on any: decisions all ranks must take together.
  bool any(bool own);
  // Wall time this rank has spent in the collectives so far (waiting for slower ranks included).
  double communication_s() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace posefree
