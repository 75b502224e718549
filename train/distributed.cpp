#include "train/distributed.h"

#include <charconv>
#include <chrono>
#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

namespace posefree {
namespace {

// The integer in environment variable `name`, or `fallback` when it is unset.
int env_int(const char* name, int fallback) {
  const char* text = std::getenv(name);
  if (!text) return fallback;
  const std::string s(text);
  int value = 0;
  const auto [end, error] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (s.empty() || error != std::errc() || end != s.data() + s.size())
    throw std::invalid_argument(fmt::format("distributed training: {}='{}' is not an integer", name, s));
  return value;
}

bool is_loopback(const std::string& address) {
  return address == "localhost" || address.rfind("127.", 0) == 0 || address == "::1";
}

// The flattened values (or gradients) of `parameters`, one contiguous float tensor.
torch::Tensor flatten(const std::vector<torch::Tensor>& parameters, bool gradients) {
  std::vector<torch::Tensor> parts;
  parts.reserve(parameters.size());
  for (const auto& p : parameters) {
    const torch::Tensor& t = gradients ? p.grad() : p;
    parts.push_back(t.defined() ? t.detach().reshape(-1) : torch::zeros({p.numel()}, p.options()));
  }
  return parts.empty() ? torch::zeros({0}) : torch::cat(parts);
}

// Copies consecutive pieces of `flat` back into the parameters (or their gradients).
void unflatten(const torch::Tensor& flat, const std::vector<torch::Tensor>& parameters, bool gradients) {
  torch::NoGradGuard no_grad;
  int64_t offset = 0;
  for (const auto& p : parameters) {
    const auto piece = flat.slice(0, offset, offset + p.numel()).view(p.sizes());
    offset += p.numel();
    if (!gradients) {
      p.copy_(piece);
    } else if (p.grad().defined()) {
      p.mutable_grad().copy_(piece);
    } else {
      p.mutable_grad() = piece.clone();
    }
  }
}

}  // namespace

DistributedConfig distributed_config_from_environment() {
  DistributedConfig c;
  c.world_size = env_int("WORLD_SIZE", 1);
  c.rank = env_int("RANK", 0);
  c.local_rank = env_int("LOCAL_RANK", c.rank);
  c.master_port = env_int("MASTER_PORT", c.master_port);
  if (const char* addr = std::getenv("MASTER_ADDR"); addr && *addr) c.master_addr = addr;
  if (c.world_size < 1)
    throw std::invalid_argument(fmt::format("distributed training: WORLD_SIZE={} must be at least 1", c.world_size));
  if (c.rank < 0 || c.rank >= c.world_size)
    throw std::invalid_argument(fmt::format("distributed training: RANK={} is not in [0, WORLD_SIZE={})", c.rank, c.world_size));
  if (c.local_rank < 0)
    throw std::invalid_argument(fmt::format("distributed training: LOCAL_RANK={} is negative", c.local_rank));
  if (c.master_port < 1 || c.master_port > 65535)
    throw std::invalid_argument(fmt::format("distributed training: MASTER_PORT={} is not in 1-65535", c.master_port));
  return c;
}

struct DataParallel::Impl {
  DistributedConfig config;
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
  mutable double communication_s = 0;

  // Waits for `work`, turning Gloo's and c10d's errors (a closed connection, a timeout) into one
  // message that says what to do.
  void wait(const c10::intrusive_ptr<c10d::Work>& work, const char* what) const {
    const auto start = std::chrono::steady_clock::now();
    try {
      work->wait(config.timeout);
      communication_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format(
          "distributed training: {} on rank {} of {} failed: another rank died or did not answer within {} s "
          "(resume the run from its last checkpoint with --resume). Cause: {}",
          what, config.rank, config.world_size, config.timeout.count() / 1000.0, e.what()));
    }
  }
};

DataParallel::DataParallel(const DistributedConfig& config) : impl_(std::make_unique<Impl>()) {
  impl_->config = config;
  if (config.world_size == 1) return;
  try {
    c10d::TCPStoreOptions options;
    options.port = static_cast<uint16_t>(config.master_port);
    options.isServer = config.rank == 0;
    options.numWorkers = static_cast<size_t>(config.world_size);
    options.waitWorkers = true;
    options.timeout = config.timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(config.master_addr, options);

    auto gloo = c10d::ProcessGroupGloo::Options::create(config.timeout);
    // On one machine the ranks talk over loopback; across machines each rank binds the interface
    // GLOO_SOCKET_IFNAME names (as torch.distributed does), else its hostname's address.
    if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname && *ifname)
      gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    else if (is_loopback(config.master_addr))
      gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      gloo->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, config.rank, config.world_size, gloo);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format(
        "distributed training: rank {} of {} could not meet the others at {}:{} within {} s (is every rank "
        "started, with the same MASTER_ADDR, MASTER_PORT and WORLD_SIZE, and the port free on rank 0's "
        "machine?). Cause: {}",
        config.rank, config.world_size, config.master_addr, config.master_port, config.timeout.count() / 1000.0,
        e.what()));
  }
}

DataParallel::~DataParallel() = default;

int DataParallel::rank() const { return impl_->config.rank; }
double DataParallel::communication_s() const { return impl_->communication_s; }
int DataParallel::world_size() const { return impl_->config.world_size; }

void DataParallel::average_gradients(const std::vector<torch::Tensor>& parameters, double weight) {
  if (world_size() == 1) return;
  const torch::Tensor gradients = flatten(parameters, true);
  const int64_t n = gradients.numel();
  std::vector<torch::Tensor> flat{torch::cat({gradients * float(weight), torch::full({1}, float(weight))})};
  impl_->wait(impl_->group->allreduce(flat), "averaging the gradients");
  const float total = flat[0][n].item<float>();
  if (!(total > 0))
    throw std::logic_error(fmt::format("distributed training: the ranks' gradient weights sum to {}", total));
  unflatten(flat[0].narrow(0, 0, n).div_(total), parameters, true);
}

void DataParallel::broadcast_parameters(const std::vector<torch::Tensor>& parameters) {
  if (world_size() == 1) return;
  std::vector<torch::Tensor> flat{flatten(parameters, false).contiguous()};
  c10d::BroadcastOptions options;
  options.rootRank = 0;
  impl_->wait(impl_->group->broadcast(flat, options), "broadcasting rank 0's parameters");
  unflatten(flat[0], parameters, false);
}

double DataParallel::max_abs_difference(const std::vector<torch::Tensor>& parameters) {
  if (world_size() == 1) return 0.0;
  const torch::Tensor mine = flatten(parameters, false).contiguous();  // a fresh tensor: reduced in place
  std::vector<torch::Tensor> high{mine}, low{mine.clone()};
  c10d::AllreduceOptions max_options, min_options;
  max_options.reduceOp = c10d::ReduceOp::MAX;
  min_options.reduceOp = c10d::ReduceOp::MIN;
  impl_->wait(impl_->group->allreduce(high, max_options), "comparing the replicas");
  impl_->wait(impl_->group->allreduce(low, min_options), "comparing the replicas");
  return high[0].numel() ? (high[0] - low[0]).max().item<double>() : 0.0;
}

double DataParallel::sum(double value) {
  if (world_size() == 1) return value;
  std::vector<torch::Tensor> t{torch::full({1}, value, torch::kFloat64)};
  impl_->wait(impl_->group->allreduce(t), "summing over the ranks");
  return t[0].item<double>();
}

bool DataParallel::any(bool own) { return world_size() == 1 ? own : sum(own ? 1.0 : 0.0) > 0; }

}  // namespace posefree
