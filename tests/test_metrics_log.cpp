// RUN/metrics.jsonl: CleanRL's key names, old logs read in today's keys, and the trim on resume.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "train/metrics_log.h"

namespace posefree {
namespace {

TEST(MetricsLog, KeysAreCleanRlsWhereItHasThem) {
  IterationMetrics m;
  m.iteration = 7, m.phase = "ppo", m.samples = 4096, m.samples_per_s = 512, m.episode_return = 1.5;
  m.policy_loss = -0.1, m.approx_kl = 0.01, m.clip_fraction = 0.2, m.ppo_updates = 8;
  m.evaluated = true, m.heldout = {.n = 33, .add_01d = 28.3};
  m.heldout_objects = {{1, {.n = 20}}, {5, {.n = 13}}};
  const nlohmann::json j = to_json(m);
  EXPECT_EQ(j["iteration"], 7);
  EXPECT_EQ(j["global_step"], 4096);
  EXPECT_EQ(j["charts/SPS"], 512);
  EXPECT_EQ(j["charts/episodic_return"], 1.5);
  EXPECT_EQ(j["losses/policy_loss"], -0.1);
  EXPECT_EQ(j["losses/approx_kl"], 0.01);
  EXPECT_EQ(j["losses/clipfrac"], 0.2);
  EXPECT_EQ(j["eval/add_0.1d"], 28.3);
  EXPECT_EQ(j["eval/obj_5/n"], 13);
  EXPECT_FALSE(j.contains("losses/imitation_loss"));  // not an imitation iteration
  EXPECT_EQ(upgrade_metrics_line(j), j);
}

// A line as posefree wrote it before these keys: flat names and a nested held-out object.
TEST(MetricsLog, OldLinesReadInTodaysKeys) {
  const auto old = nlohmann::json::parse(R"({"iteration": 3, "phase": "imitation", "samples": 100,
      "samples_per_s": 50.0, "elapsed_s": 12.5, "final_iou": 0.7, "clip_fraction": 0.1,
      "heldout": {"n": 33, "add_0.1d": 9.1}, "heldout_objects": {"1": {"n": 20}, "5": {"n": 13}}})");
  const nlohmann::json j = upgrade_metrics_line(old);
  EXPECT_EQ(j["iteration"], 3);
  EXPECT_EQ(j["phase"], "imitation");
  EXPECT_EQ(j["global_step"], 100);
  EXPECT_EQ(j["charts/SPS"], 50.0);
  EXPECT_EQ(j["time/elapsed_s"], 12.5);
  EXPECT_EQ(j["charts/final_iou"], 0.7);
  EXPECT_EQ(j["losses/clipfrac"], 0.1);
  EXPECT_EQ(j["eval/add_0.1d"], 9.1);
  EXPECT_EQ(j["eval/obj_5/n"], 13);
  for (const char* gone : {"samples", "samples_per_s", "elapsed_s", "final_iou", "heldout", "heldout_objects"})
    EXPECT_FALSE(j.contains(gone)) << gone;
}

// A resumed run trims the log to its checkpoint's iteration, keeps it in today's keys, and drops
// a last line a kill cut short; a bad line elsewhere is an error naming the file and line.
TEST(MetricsLog, TrimKeepsFinishedIterationsInTodaysKeys) {
  const auto path = std::filesystem::temp_directory_path() / "posefree_test_metrics.jsonl";
  std::ofstream(path) << R"({"iteration": 1, "samples": 10, "elapsed_s": 1.0})" << '\n'
                      << to_json({.iteration = 2, .elapsed_s = 2.0}).dump() << '\n'
                      << to_json({.iteration = 3}).dump() << '\n'
                      << R"({"iteration": 4, "glob)";
  const nlohmann::json last = trim_metrics_log(path, 2);
  EXPECT_EQ(last["iteration"], 2);
  EXPECT_EQ(last["time/elapsed_s"], 2.0);
  std::ifstream in(path);
  std::string first, second, third;
  std::getline(in, first), std::getline(in, second);
  EXPECT_FALSE(std::getline(in, third));
  EXPECT_EQ(nlohmann::json::parse(first)["global_step"], 10);

  std::ofstream(path) << "{\"iteration\": 1}\nnot json\n{\"iteration\": 2}\n";
  try {
    trim_metrics_log(path, 5);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(":2:"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

// best_policy.pt and early stopping: the best is the first of the highest ADD + Proj.2D, and a
// resumed run counts the evaluations after it from the log, held-out evaluations not among them.
TEST(MetricsLog, ValidationProgressCountsEvaluationsSinceTheBest) {
  ValidationProgress p;
  const HeldOut starts_at_15{.proj2d_5px = 0, .proj2d_5px_initial = 15};
  EXPECT_TRUE(p.add(starts_at_15, 5));
  EXPECT_FALSE(p.add(starts_at_15, 6));  // not better, but nothing learnt yet: not counted
  EXPECT_EQ(p.since_best, 0);
  EXPECT_TRUE(p.add({.proj2d_5px = 10, .add_01d = 0}, 10));
  EXPECT_TRUE(p.add({.proj2d_5px = 20, .add_01d = 5}, 20));
  EXPECT_FALSE(p.add({.proj2d_5px = 25, .add_01d = 0}, 30));  // 25 = 25: not better
  EXPECT_FALSE(p.add({.proj2d_5px = 5, .add_01d = 5}, 40));
  EXPECT_EQ(p.best_iteration, 20);
  EXPECT_EQ(p.best_score, 25);
  EXPECT_EQ(p.since_best, 2);

  const auto path = std::filesystem::temp_directory_path() / "posefree_test_validation.jsonl";
  const auto evaluation = [](int iteration, double proj, const char* set) {
    IterationMetrics m{.iteration = iteration};
    m.evaluated = true, m.eval_set = set, m.heldout = {.n = 4, .proj2d_5px = proj};
    return to_json(m).dump();
  };
  std::ofstream(path) << evaluation(10, 30, "validation") << '\n' << to_json({.iteration = 11}).dump() << '\n'
                      << evaluation(20, 50, "validation") << '\n' << evaluation(25, 90, "held-out") << '\n'
                      << evaluation(30, 40, "validation") << '\n';
  const ValidationProgress logged = validation_progress(path);
  EXPECT_EQ(logged.best_iteration, 20);
  EXPECT_EQ(logged.best_score, 50);
  EXPECT_EQ(logged.since_best, 1);
  EXPECT_EQ(nlohmann::json::parse(evaluation(10, 30, "validation"))["eval/set"], "validation");
  std::filesystem::remove(path);
  EXPECT_EQ(validation_progress(path).best_score, -1);  // no log: no evaluation yet
}

}  // namespace
}  // namespace posefree
