// Data-parallel primitives (train/distributed.h) across real processes on loopback: two ranks
// of the policy network that average their gradients take the same steps (replicas equal
// exactly) and the steps of one process on both ranks' batches together (to float tolerance); a
// rank that dies is an error on the other within the timeout; the environment's variables are
// read as torchrun sets them.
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

#include "tests/error_message.h"
#include "tests/scratch_dir.h"
#include "train/distributed.h"
#include "train/local_ranks.h"
#include "train/policy.h"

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
    const auto v = values(parameters);
    std::ofstream(out / fmt::format("rank{}.bin", config.rank), std::ios::binary)
        .write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * sizeof(float)));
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
  for (int rank = 0; rank < 2; ++rank) {
    std::ifstream in(dir.path() / fmt::format("rank{}.bin", rank), std::ios::binary);
    std::vector<float> got(expected.size());
    in.read(reinterpret_cast<char*>(got.data()), std::streamsize(got.size() * sizeof(float)));
    ASSERT_EQ(in.gcount(), std::streamsize(got.size() * sizeof(float)));
    double worst = 0;
    for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, double(std::abs(got[i] - expected[i])));
    EXPECT_LT(worst, 1e-5) << "rank " << rank;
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
