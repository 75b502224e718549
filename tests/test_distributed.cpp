// Data-parallel training (train/distributed.h) across real processes on loopback: two ranks of
// the policy network that average their gradients take the same steps (replicas equal exactly)
// and the steps of one process on both ranks' batches together (to float tolerance); two ranks
// of the trainer, B environments each, train the policy one process with 2 B environments and
// the same seeds trains; a rank that dies is an error on the other within the timeout; the
// environment's variables are read as torchrun sets them.
//
// The parent test starts this executable again as each rank (run_local_ranks, as posefree train
// --nproc does: --gtest_filter on the worker test, POSEFREE_TEST_WORKER naming the scenario), so
// every rank is a fresh process, as under torchrun.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "envs/synth.h"
#include "tests/error_message.h"
#include "tests/scratch_dir.h"
#include "tests/tiny_train_config.h"
#include "tests/vk_test_env.h"
#include "train/distributed.h"
#include "train/local_ranks.h"
#include "train/policy.h"
#include "train/trainer.h"

namespace posefree {
namespace {

constexpr int kSteps = 3;
constexpr int kBatch = 4;

// Runs `world` ranks of this executable's worker test with scenario `worker`, writing into `out`.
RankExits run_ranks(const std::string& worker, int world, const std::filesystem::path& out) {
  return run_local_ranks({"/proc/self/exe", "--gtest_filter=DistributedWorker.Run"}, world,
                         {"POSEFREE_TEST_WORKER=" + worker, "POSEFREE_TEST_OUT=" + out.string()}, std::nullopt,
                         std::chrono::seconds(120));
}

PolicyNet make_net(uint64_t seed) {
  torch::manual_seed(seed);
  return PolicyNet(NetworkConfig{}, 64, 48);
}

// Rank `rank`'s minibatch of step `step`: random states, a loss of every head.
torch::Tensor loss_of(PolicyNet& net, int rank, int step) {
  torch::manual_seed(1000 + 10 * rank + step);
  const auto states = torch::randint(0, 256, {kBatch, 48, 64, 8}).to(torch::kUInt8);
  const PolicyOutput out = net->forward(states);
  return out.rotation.pow(2).mean() + out.translation.sin().mean() + out.value.pow(2).mean();
}

std::vector<float> values(const std::vector<torch::Tensor>& parameters) {
  std::vector<float> v;
  for (const auto& p : parameters) {
    const auto c = p.detach().contiguous().reshape(-1);
    v.insert(v.end(), c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  }
  return v;
}

void write_values(const std::filesystem::path& path, const std::vector<float>& v) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * sizeof(float)));
}

// The `n` values a rank wrote (write_values), or a failure.
std::vector<float> read_values(const std::filesystem::path& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::vector<float> v(n);
  in.read(reinterpret_cast<char*>(v.data()), std::streamsize(n * sizeof(float)));
  EXPECT_EQ(in.gcount(), std::streamsize(n * sizeof(float))) << path;
  return v;
}

double max_abs_difference(const std::vector<float>& a, const std::vector<float>& b) {
  double worst = a.size() == b.size() ? 0.0 : INFINITY;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) worst = std::max(worst, double(std::abs(a[i] - b[i])));
  return worst;
}

constexpr int kTrainerIterations = 2;

// The trainer's equivalence run: PPO with every valid step of a rollout in its one minibatch and
// advantages left unnormalised (each rank would normalise its own half), no V-trace (each rank
// samples its own replay): then N ranks of B environments are one process of N B environments.
TrainConfig equivalence_config(int num_envs) {
  TrainConfig c = testing::tiny_train_config();
  c.env.num_envs = num_envs;
  c.ppo.batch = 4096;
  c.ppo.normalize_advantages = false;
  c.vtrace.on_off_ratio = 0;
  c.run.iterations = kTrainerIterations;
  c.run.threads = 1;
  c.run.seed = 3;
  return c;
}

// The synthetic dataset at `dir`, opened on the first call (each process of the test uses one).
const BopDataset& open_toy(const std::filesystem::path& dir) {
  static const BopDataset d = BopDataset::open({.root = dir, .split = "train", .min_visib_fract = 0.5});
  return d;
}

// What each rank does, by scenario (POSEFREE_TEST_WORKER); skipped when run as a plain test.
TEST(DistributedWorker, Run) {
  const char* worker = std::getenv("POSEFREE_TEST_WORKER");
  if (!worker) GTEST_SKIP() << "a rank of the DataParallel tests, started by them";
  const std::filesystem::path out = std::getenv("POSEFREE_TEST_OUT");
  DistributedConfig config = distributed_config_from_environment();
  config.timeout = std::chrono::seconds(20);
  const std::string scenario = worker;
  if (scenario == "train") {
    DataParallel dp(config);
    PolicyNet net = make_net(100 + uint64_t(config.rank));  // different initial weights per rank
    const auto parameters = net->parameters();
    ASSERT_GT(dp.max_abs_difference(parameters), 0.0);
    dp.broadcast_parameters(parameters);
    ASSERT_EQ(dp.max_abs_difference(parameters), 0.0);
    torch::optim::Adam optimizer(parameters, torch::optim::AdamOptions(1e-3));
    for (int step = 0; step < kSteps; ++step) {
      optimizer.zero_grad();
      loss_of(net, config.rank, step).backward();
      dp.average_gradients(parameters);
      optimizer.step();
      ASSERT_EQ(dp.max_abs_difference(parameters), 0.0) << "step " << step;
    }
    ASSERT_EQ(dp.sum(config.rank + 1.0), 3.0);
    write_values(out / fmt::format("rank{}.bin", config.rank), values(parameters));
  } else if (scenario == "trainer") {
    Trainer trainer(testing::shared_context(), open_toy(std::getenv("POSEFREE_TEST_DATA")), equivalence_config(4),
                    out / fmt::format("run{}", config.rank), config);
    for (int k = 1; k <= kTrainerIterations; ++k) {
      const IterationMetrics m = trainer.iterate();
      ASSERT_EQ(m.world_size, 2);
      ASSERT_EQ(m.replica_max_abs_diff, 0.0) << "iteration " << k;
      write_values(out / fmt::format("rank{}_iteration{}.bin", config.rank, k), trainer.parameters());
    }
  } else if (scenario == "die") {
    DataParallel dp(config);
    if (config.rank == 1) std::_Exit(3);  // dies after the rendezvous, before the first collective
    PolicyNet net = make_net(1);
    const auto parameters = net->parameters();
    loss_of(net, 0, 0).backward();
    const std::string message = testing::error_message<std::runtime_error>([&] { dp.average_gradients(parameters); });
    ASSERT_NE(message.find("averaging the gradients on rank 0 of 2 failed"), std::string::npos) << message;
    ASSERT_NE(message.find("--resume"), std::string::npos) << message;
  } else {
    FAIL() << "unknown scenario " << scenario;
  }
}

TEST(DataParallel, TwoRanksTakeTheStepsOfOneProcessOnBothBatches) {
  const testing::ScratchDir dir("distributed_train");
  const RankExits r = run_ranks("train", 2, dir.path());
  ASSERT_EQ(r.codes, (std::vector<int>{0, 0}));
  // One process, rank 0's initial weights, the mean of both ranks' losses per step.
  PolicyNet net = make_net(100);
  const auto parameters = net->parameters();
  torch::optim::Adam optimizer(parameters, torch::optim::AdamOptions(1e-3));
  for (int step = 0; step < kSteps; ++step) {
    optimizer.zero_grad();
    (0.5 * (loss_of(net, 0, step) + loss_of(net, 1, step))).backward();
    optimizer.step();
  }
  const std::vector<float> expected = values(parameters);
  for (int rank = 0; rank < 2; ++rank)
    EXPECT_LT(max_abs_difference(read_values(dir.path() / fmt::format("rank{}.bin", rank), expected.size()), expected),
              1e-5)
        << "rank " << rank;
}

TEST(DataParallel, TwoTrainerRanksTrainAsOneProcessWithTheirEnvironmentsTogether) {
  const testing::ScratchDir dir("distributed_trainer");
  vulkan::Context& ctx = testing::shared_context();
  write_synthetic_dataset(ctx, {.mesh = std::string(POSEFREE_ASSETS_DIR) + "/toy_figure.ply", .out = dir.path() / "data",
                                .overwrite = true, .images = 16, .seed = 5});
  const RankExits r = run_local_ranks({"/proc/self/exe", "--gtest_filter=DistributedWorker.Run"}, 2,
                                      {"POSEFREE_TEST_WORKER=trainer", "POSEFREE_TEST_OUT=" + dir.path().string(),
                                       "POSEFREE_TEST_DATA=" + (dir.path() / "data").string()},
                                      std::nullopt, std::chrono::seconds(300));
  ASSERT_EQ(r.codes, (std::vector<int>{0, 0}));
  const BopDataset& data = open_toy(dir.path() / "data");
  Trainer one(ctx, data, equivalence_config(8), dir.path() / "one");  // slots 0-3 rank 0's, 4-7 rank 1's
  Trainer half(ctx, data, equivalence_config(4), dir.path() / "half");  // rank 0's alone
  const std::vector<float> initial = one.parameters();
  for (int k = 1; k <= kTrainerIterations; ++k) {
    one.iterate();
    half.iterate();
    const std::vector<float> expected = one.parameters();
    const double moved = max_abs_difference(expected, initial);
    const double off_by_half = max_abs_difference(half.parameters(), expected);
    for (int rank = 0; rank < 2; ++rank) {
      const auto got = read_values(dir.path() / fmt::format("rank{}_iteration{}.bin", rank, k), expected.size());
      // Float rounding differs (sums over other batch shapes), Adam's first steps are about lr
      // each, so 1e-5 is a few percent of a step; half the batch alone is a different step.
      EXPECT_LT(max_abs_difference(got, expected), 1e-5) << "rank " << rank << ", iteration " << k;
    }
    EXPECT_GT(moved, 1e-4) << "iteration " << k;
    EXPECT_GT(off_by_half, 1e-4) << "iteration " << k;
  }
}

TEST(DataParallel, ADeadRankIsAnErrorOnTheOtherWithinTheTimeout) {
  const testing::ScratchDir dir("distributed_die");
  const RankExits r = run_ranks("die", 2, dir.path());
  EXPECT_EQ(r.codes, (std::vector<int>{0, 3}));  // rank 0's test passed: it got the error
  EXPECT_LT(r.seconds, 60.0);
}

TEST(DataParallel, ARankAloneGivesUpAtTheTimeoutNamingTheAddress) {
  DistributedConfig c;
  c.world_size = 2;
  c.master_port = free_local_port();
  c.timeout = std::chrono::seconds(2);
  const auto start = std::chrono::steady_clock::now();
  const std::string message = testing::error_message<std::runtime_error>([&] { DataParallel dp(c); });
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 30.0);
  EXPECT_NE(message.find(fmt::format("rank 0 of 2 could not meet the others at 127.0.0.1:{}", c.master_port)),
            std::string::npos)
      << message;
}

TEST(DataParallel, OneRankIsTheIdentity) {
  DataParallel dp(DistributedConfig{});
  PolicyNet net = make_net(5);
  const auto parameters = net->parameters();
  loss_of(net, 0, 0).backward();
  const std::vector<float> before = values(parameters);
  std::vector<torch::Tensor> grads;
  for (const auto& p : parameters) grads.push_back(p.grad().defined() ? p.grad().clone() : torch::Tensor());
  dp.average_gradients(parameters);
  dp.broadcast_parameters(parameters);
  for (size_t i = 0; i < parameters.size(); ++i) {
    ASSERT_EQ(grads[i].defined(), parameters[i].grad().defined()) << i;  // none made up
    if (grads[i].defined()) {
      EXPECT_TRUE(torch::equal(grads[i], parameters[i].grad())) << i;
    }
  }
  EXPECT_EQ(values(parameters), before);
  EXPECT_EQ(dp.max_abs_difference(parameters), 0.0);
  EXPECT_EQ(dp.sum(2.5), 2.5);
}

// Sets the variables for one scope, restoring what was there.
class ScopedEnv {
 public:
  ScopedEnv(std::vector<std::pair<std::string, const char*>> vars) {
    for (auto& [name, value] : vars) {
      const char* old = std::getenv(name.c_str());
      saved_.emplace_back(name, old ? std::optional<std::string>(old) : std::nullopt);
      value ? setenv(name.c_str(), value, 1) : unsetenv(name.c_str());
    }
  }
  ~ScopedEnv() {
    for (auto& [name, value] : saved_) value ? setenv(name.c_str(), value->c_str(), 1) : unsetenv(name.c_str());
  }

 private:
  std::vector<std::pair<std::string, std::optional<std::string>>> saved_;
};

TEST(DistributedConfig, ReadsTorchrunsVariables) {
  {
    const ScopedEnv env({{"WORLD_SIZE", nullptr}, {"RANK", nullptr}, {"LOCAL_RANK", nullptr},
                         {"MASTER_ADDR", nullptr}, {"MASTER_PORT", nullptr}});
    const DistributedConfig c = distributed_config_from_environment();
    EXPECT_EQ(c.world_size, 1);
    EXPECT_EQ(c.rank, 0);
    EXPECT_EQ(c.master_addr, "127.0.0.1");
    EXPECT_EQ(c.master_port, 29500);
  }
  {
    const ScopedEnv env({{"WORLD_SIZE", "8"}, {"RANK", "5"}, {"LOCAL_RANK", "1"},
                         {"MASTER_ADDR", "node07"}, {"MASTER_PORT", "23456"}});
    const DistributedConfig c = distributed_config_from_environment();
    EXPECT_EQ(c.world_size, 8);
    EXPECT_EQ(c.rank, 5);
    EXPECT_EQ(c.local_rank, 1);
    EXPECT_EQ(c.master_addr, "node07");
    EXPECT_EQ(c.master_port, 23456);
  }
  const auto message = [](std::vector<std::pair<std::string, const char*>> vars) {
    const ScopedEnv env(std::move(vars));
    return testing::invalid_argument_message([] { distributed_config_from_environment(); });
  };
  EXPECT_EQ(message({{"WORLD_SIZE", "2"}, {"RANK", "2"}, {"LOCAL_RANK", nullptr}, {"MASTER_PORT", nullptr}}),
            "distributed training: RANK=2 is not in [0, WORLD_SIZE=2)");
  EXPECT_EQ(message({{"WORLD_SIZE", "two"}, {"RANK", "0"}}), "distributed training: WORLD_SIZE='two' is not an integer");
  EXPECT_EQ(message({{"WORLD_SIZE", "2"}, {"RANK", "0"}, {"MASTER_PORT", "70000"}}),
            "distributed training: MASTER_PORT=70000 is not in 1-65535");
}

}  // namespace
}  // namespace posefree
