#include "train/checkpoint.h"

#include <sstream>
#include <stdexcept>

#include "engine/atomic_file.h"
#include "train/archive_integrity.h"

namespace posefree {
namespace {

torch::serialize::InputArchive open_archive(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path))
    throw std::invalid_argument("checkpoint " + path.string() + " does not exist (train with posefree train)");
  try {
    check_archive_integrity(path);
  } catch (const ArchiveError& e) {
    throw std::invalid_argument(e.what());
  }
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path.string());
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + path.string() + " cannot be read: " + e.what_without_backtrace());
  }
  return archive;
}

// Reads one entry, turning LibTorch's error for a missing or mismatched one into ours.
template <typename F>
void read_entry(const std::filesystem::path& path, const char* what, F&& read) {
  try {
    read();
  } catch (const c10::Error& e) {
    throw std::invalid_argument("checkpoint " + path.string() + ": its " + what +
                                " does not fit (" + e.what_without_backtrace() + ")");
  }
}

enum class Precision { kFull, kHalf };

// Module::save's layout (a module's own tensors, then one archive per child); kHalf stores every
// floating tensor in half precision: a policy file a repository can ship (1.6 MB for the light
// network, not 3.2), with no loss refine can measure (assets/policies/README.md).
void save_weights(const torch::nn::Module& module, torch::serialize::OutputArchive& archive, Precision precision) {
  const auto stored = [&](const torch::Tensor& t) {
    return precision == Precision::kHalf && t.is_floating_point() ? t.to(torch::kHalf) : t;
  };
  for (const auto& p : module.named_parameters(/*recurse=*/false)) archive.write(p.key(), stored(p.value()));
  for (const auto& b : module.named_buffers(/*recurse=*/false)) archive.write(b.key(), stored(b.value()), true);
  for (const auto& child : module.named_children()) {
    torch::serialize::OutputArchive child_archive(archive.compilation_unit());
    save_weights(*child.value(), child_archive, precision);
    archive.write(child.key(), child_archive);
  }
}

// Module::load, but each stored tensor is copied into the network's own (float) one, so a policy
// file's half-precision weights load too (Module::load keeps a stored tensor's type), and a
// tensor of another shape is an error rather than a resized network.
void load_weights(torch::nn::Module& module, torch::serialize::InputArchive& archive) {
  torch::NoGradGuard no_grad;
  const auto load = [&](const std::string& key, torch::Tensor& into, bool is_buffer) {
    torch::Tensor stored;
    archive.read(key, stored, is_buffer);
    TORCH_CHECK(stored.sizes() == into.sizes(), key, " is ", stored.sizes(), ", the network's ", into.sizes());
    into.copy_(stored);
  };
  for (auto& p : module.named_parameters(/*recurse=*/false)) load(p.key(), p.value(), false);
  for (auto& b : module.named_buffers(/*recurse=*/false)) load(b.key(), b.value(), true);
  for (const auto& child : module.named_children()) {
    torch::serialize::InputArchive child_archive;
    archive.read(child.key(), child_archive);
    load_weights(*child.value(), child_archive);
  }
}

// The entries a policy file and a checkpoint share; the optimiser's is the checkpoint's own.
torch::serialize::OutputArchive policy_archive(const PolicyNet& net, const TrainConfig& config,
                                               const CheckpointInfo& info, Precision precision) {
  torch::serialize::OutputArchive archive, model;
  save_weights(*net, model, precision);
  archive.write("model", model);
  archive.write("iteration", torch::tensor(int64_t(info.iteration)));
  archive.write("samples", torch::tensor(info.samples));
  archive.write("config", c10::IValue(to_toml(config)));
  return archive;
}

void save_archive(const std::filesystem::path& path, torch::serialize::OutputArchive& archive) {
  std::ostringstream bytes;
  archive.save_to(bytes);
  write_file_atomically(path, bytes.view());
}

}  // namespace

void write_checkpoint(const std::filesystem::path& path, const PolicyNet& net,
                      const torch::optim::Optimizer& optimizer, const TrainConfig& config,
                      const CheckpointInfo& info, const PolicyNet* average) {
  auto archive = policy_archive(net, config, info, Precision::kFull);  // resuming continues exactly
  torch::serialize::OutputArchive optim;
  optimizer.save(optim);
  archive.write("optimizer", optim);
  if (average) {
    torch::serialize::OutputArchive weights;
    save_weights(**average, weights, Precision::kFull);
    archive.write("average", weights);
  }
  archive.write("replay_rng", c10::IValue(info.replay_rng));
  save_archive(path, archive);
}

void write_policy(const std::filesystem::path& path, const PolicyNet& net, const TrainConfig& config,
                  const CheckpointInfo& info) {
  auto archive = policy_archive(net, config, info, Precision::kHalf);
  save_archive(path, archive);
}

CheckpointInfo read_checkpoint(const std::filesystem::path& path, PolicyNet& net,
                               torch::optim::Optimizer& optimizer, PolicyNet* average) {
  auto archive = open_archive(path);
  CheckpointInfo info;
  read_entry(path, "network", [&] {
    torch::serialize::InputArchive model;
    archive.read("model", model);
    load_weights(*net, model);
  });
  if (average) {
    read_entry(path, "weight average", [&] {
      torch::serialize::InputArchive weights;
      if (!archive.try_read("average", weights)) archive.read("model", weights);
      load_weights(**average, weights);
    });
  }
  read_entry(path, "optimiser state", [&] {
    torch::serialize::InputArchive optim;
    if (!archive.try_read("optimizer", optim))
      throw std::invalid_argument("checkpoint " + path.string() +
                                  " is a policy file (network and configuration only): resume from the "
                                  "run's checkpoint.pt");
    optimizer.load(optim);
  });
  read_entry(path, "progress", [&] {
    torch::Tensor it, samples;
    archive.read("iteration", it);
    archive.read("samples", samples);
    info.iteration = int(it.item<int64_t>());
    info.samples = samples.item<int64_t>();
    c10::IValue rng;
    archive.read("replay_rng", rng);
    info.replay_rng = rng.toStringRef();
  });
  return info;
}

TrainConfig checkpoint_config(const std::filesystem::path& path) {
  auto archive = open_archive(path);
  c10::IValue text;
  read_entry(path, "configuration", [&] { archive.read("config", text); });
  return parse_stored_train_config(text.toStringRef(), path.string() + " (its config)");
}

TrainedPolicy load_policy(const std::filesystem::path& path) {
  TrainedPolicy p{checkpoint_config(path)};
  p.net = PolicyNet(p.config.network, p.config.env.observation.width, p.config.env.observation.height);
  auto archive = open_archive(path);
  read_entry(path, "network", [&] {
    torch::serialize::InputArchive model;
    archive.read("model", model);
    load_weights(*p.net, model);
  });
  p.net->eval();
  return p;
}

}  // namespace posefree
