// BOP results files (envs/bop_results.h): exact round trips, tolerant reading of files from
// other tools, an error naming the line for every malformed input, and atomic writing.
#include "envs/bop_results.h"

#include <gtest/gtest.h>

#include "tests/scratch_dir.h"

#include <fmt/format.h>
#include <glm/gtc/quaternion.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <sstream>

namespace posefree {
namespace {

namespace fs = std::filesystem;

constexpr const char* kHeader = "scene_id,im_id,obj_id,score,R,t,time\n";

// The example line of the header comment: R as other tools write it, rounded to 4 decimals.
constexpr const char* kBopLine =
    "2,3,1,0.95,0.8754 0.4787 -0.0686 0.3746 -0.7611 -0.5297 -0.3057 0.4380 -0.8455,"
    "161.69 -113.74 1112.83,0.12";

// Uniformly distributed rotation: a normalised 4D Gaussian is a uniform unit quaternion.
glm::dmat3 random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  const glm::dquat q = glm::normalize(glm::dquat(normal(rng), normal(rng), normal(rng), normal(rng)));
  return glm::mat3_cast(q);
}

std::vector<BopResult> random_results(std::mt19937& rng, int count) {
  std::uniform_int_distribution<int> id(0, 1000);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> offset(-300.0, 300.0);
  std::vector<BopResult> results(count);
  for (BopResult& r : results) {
    r.scene_id = id(rng);
    r.im_id = id(rng);
    r.obj_id = id(rng);
    r.score = unit(rng);
    r.pose.R = random_rotation(rng);
    r.pose.t = {offset(rng), offset(rng), 500.0 + 2000.0 * unit(rng)};
    r.time_s = unit(rng) < 0.2 ? -1.0 : 3.0 * unit(rng);
  }
  return results;
}

std::vector<BopResult> read_text(const std::string& text) {
  std::istringstream in(text);
  return read_bop_results(in, "mem.csv");
}

std::string write_text(std::span<const BopResult> results) {
  std::ostringstream out;
  write_bop_results(out, results, "mem.csv");
  return out.str();
}

// Expects `body` to throw BopResultsError whose message starts with `prefix` (it names the
// source and line) and contains `reason`.
void expect_error(const std::function<void()>& body, const std::string& prefix, const std::string& reason) {
  try {
    body();
    ADD_FAILURE() << "no BopResultsError; expected " << prefix << " ... " << reason;
  } catch (const BopResultsError& e) {
    const std::string message = e.what();
    EXPECT_TRUE(message.starts_with(prefix)) << message;
    EXPECT_NE(message.find(reason), std::string::npos) << message;
  }
}

void expect_read_error(const std::string& text, const std::string& prefix, const std::string& reason) {
  expect_error([&] { read_text(text); }, prefix, reason);
}

void expect_same(const BopResult& a, const BopResult& b) {
  EXPECT_EQ(a.scene_id, b.scene_id);
  EXPECT_EQ(a.im_id, b.im_id);
  EXPECT_EQ(a.obj_id, b.obj_id);
  EXPECT_EQ(a.score, b.score);
  EXPECT_EQ(a.pose.R, b.pose.R);
  EXPECT_EQ(a.pose.t, b.pose.t);
  EXPECT_EQ(a.time_s, b.time_s);
}

TEST(BopResults, StreamRoundTripIsExact) {
  std::mt19937 rng(7);
  const std::vector<BopResult> written = random_results(rng, 200);
  const std::vector<BopResult> read = read_text(write_text(written));
  ASSERT_EQ(read.size(), written.size());
  for (size_t i = 0; i < read.size(); ++i) {
    SCOPED_TRACE(i);
    expect_same(read[i], written[i]);
    EXPECT_EQ(read[i].line, int(i) + 2);  // line 1 is the header
  }
}

TEST(BopResults, WritesBopLayout) {
  BopResult r;
  r.scene_id = 2;
  r.im_id = 3;
  r.obj_id = 1;
  r.score = 0.5;
  r.pose = pose_from_bop({0, -1, 0, 1, 0, 0, 0, 0, 1}, {10.25, -20, 1000});
  EXPECT_EQ(write_text({&r, 1}), std::string(kHeader) + "2,3,1,0.5,0 -1 0 1 0 0 0 0 1,10.25 -20 1000,-1\n");
  EXPECT_EQ(write_text({}), kHeader);
}

TEST(BopResults, ReadsHandWrittenBopLine) {
  const std::vector<BopResult> results = read_text(std::string(kHeader) + kBopLine + "\n");
  ASSERT_EQ(results.size(), 1u);
  const BopResult& r = results[0];
  EXPECT_EQ(r.scene_id, 2);
  EXPECT_EQ(r.im_id, 3);
  EXPECT_EQ(r.obj_id, 1);
  EXPECT_EQ(r.score, 0.95);
  // Row-major: the second number is row 0, column 1 (GLM indexes [column][row]).
  EXPECT_EQ(r.pose.R[1][0], 0.4787);
  EXPECT_EQ(r.pose.R[0][1], 0.3746);
  EXPECT_EQ(r.pose.R[2][2], -0.8455);
  EXPECT_EQ(r.pose.t, glm::dvec3(161.69, -113.74, 1112.83));
  EXPECT_EQ(r.time_s, 0.12);
  EXPECT_EQ(r.line, 2);
}

// kBopRotationTolerance: 4-decimal rotations read as written; matrices beyond the dataset
// tolerance (kRotationTolerance) do not read at all.
TEST(BopResults, RotationToleranceAcceptsFourDecimalRounding) {
  std::mt19937 rng(11);
  std::vector<BopResult> rounded = random_results(rng, 500);
  for (BopResult& r : rounded)
    for (int c = 0; c < 3; ++c)
      for (int row = 0; row < 3; ++row) r.pose.R[c][row] = std::round(r.pose.R[c][row] * 1e4) / 1e4;
  const std::vector<BopResult> back = read_text(write_text(rounded));
  for (size_t i = 0; i < rounded.size(); ++i) ASSERT_EQ(back[i].pose.R, rounded[i].pose.R) << i;

  const std::string row = "2,3,1,0.95,";
  const std::string rest = ",0 0 1000,-1\n";
  expect_read_error(kHeader + row + "1.1 0 0 0 1.1 0 0 0 1.1" + rest, "mem.csv:2: ", "R is not a rotation within 0.05");
  expect_read_error(kHeader + row + "1 0 0 0 1 0 0 0 -1" + rest, "mem.csv:2: ", "|det R - 1|: 2)");
  expect_read_error(kHeader + row + "1 0 0 0 1 0 0 0.3 1" + rest, "mem.csv:2: ", "R is not a rotation");
}

// Rotations off orthonormal by as much as BOP's own ground truth (up to 0.014) read as their
// nearest rotation, close to what was written.
TEST(BopResults, RotationsWithinTheDatasetToleranceAreProjected) {
  std::mt19937 rng(12);
  std::vector<BopResult> results = random_results(rng, 200);
  std::uniform_real_distribution<double> noise(-0.004, 0.004);
  std::string text = std::string(kHeader);
  double largest = 0;
  for (BopResult& r : results) {
    for (int c = 0; c < 3; ++c)
      for (int row = 0; row < 3; ++row) r.pose.R[c][row] += noise(rng);
    largest = std::max(largest, rotation_deviation(r.pose.R));
    std::string R;
    for (double v : rotation_to_bop(r.pose.R)) R += (R.empty() ? "" : " ") + std::to_string(v);
    text += fmt::format("{},{},{},{},{},{} {} {},-1\n", r.scene_id, r.im_id, r.obj_id, r.score, R, r.pose.t.x,
                        r.pose.t.y, r.pose.t.z);
  }
  ASSERT_GT(largest, 0.01);  // as loose as LM-O's ground truth
  ASSERT_LT(largest, kRotationTolerance);
  const std::vector<BopResult> back = read_text(text);
  ASSERT_EQ(back.size(), results.size());
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_LT(rotation_deviation(back[i].pose.R), 1e-12) << i;
    for (int c = 0; c < 3; ++c)
      for (int row = 0; row < 3; ++row) EXPECT_NEAR(back[i].pose.R[c][row], results[i].pose.R[c][row], 0.02) << i;
  }
  // What a results file that reads with projected rotations holds can be written back.
  EXPECT_EQ(read_text(write_text(back)).size(), back.size());
}

TEST(BopResults, AcceptsCrlfBlankLinesWhitespaceAndBom) {
  const std::string text = "\xEF\xBB\xBF\r\n  scene_id, im_id ,obj_id,score,R,t,time \r\n\r\n \t\r\n" +
                           std::string(kBopLine) + "\r\n\r\n" +
                           " 4 , 5 ,6, 1 ,\t1  0 0  0 1 0 0 0 1 , 1 2  3 , -1 \r\n" + kBopLine;  // no final newline
  const std::vector<BopResult> results = read_text(text);
  ASSERT_EQ(results.size(), 3u);
  EXPECT_EQ(results[0].line, 5);
  EXPECT_EQ(results[1].line, 7);
  EXPECT_EQ(results[2].line, 8);
  EXPECT_EQ(results[0].pose.t, glm::dvec3(161.69, -113.74, 1112.83));
  EXPECT_EQ(results[1].obj_id, 6);
  EXPECT_EQ(results[1].pose.R, glm::dmat3(1.0));
  EXPECT_EQ(results[1].pose.t, glm::dvec3(1, 2, 3));
  EXPECT_EQ(results[1].time_s, -1.0);
}

TEST(BopResults, AcceptsAnyStandardNumberForm) {
  const std::vector<BopResult> results =
      read_text(std::string(kHeader) + "+1,007,3,.5,1.0 0 0 0 1E0 -0 0 0 +1,1e3 -2.5E-1 5.,1e-2\n");
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].scene_id, 1);
  EXPECT_EQ(results[0].im_id, 7);
  EXPECT_EQ(results[0].score, 0.5);
  EXPECT_EQ(results[0].pose.t, glm::dvec3(1000, -0.25, 5));
  EXPECT_EQ(results[0].time_s, 0.01);
}

TEST(BopResults, HeaderIsRequired) {
  expect_read_error("", "mem.csv: ", "empty, expected the header");
  expect_read_error("\n \r\n", "mem.csv: ", "empty, expected the header");
  expect_read_error("\n" + std::string(kBopLine) + "\n", "mem.csv:2: ", "expected the header");
  expect_read_error("scene_id,im_id,obj_id,score,R,t\n", "mem.csv:1: ", "expected the header");
  // Only the header, no estimates, is a valid (empty) results file.
  EXPECT_TRUE(read_text(kHeader).empty());
}

TEST(BopResults, ErrorsNameTheLineAndTheProblem) {
  const std::string good = std::string(kBopLine) + "\n";
  const std::string start = kHeader + good + "\n";  // the bad line below is line 4
  const std::string R = "1 0 0 0 1 0 0 0 1";
  const auto line = [&](const std::string& bad) { return start + bad + "\n" + good; };
  const std::string at = "mem.csv:4: ";

  expect_read_error(line("1,2,3,0.5," + R + ",1 2 3"), at, "found 6 fields, 7 expected");
  expect_read_error(line("1,2,3,0.5," + R + ",1 2 3,-1,"), at, "found 8 fields, 7 expected");
  expect_read_error(line("1,2,3,0.5,1 0 0 0 1 0 0 0,1 2 3,-1"), at, "R: found 8 numbers, 9 expected");
  expect_read_error(line("1,2,3,0.5," + R + ",1 2,-1"), at, "t: found 2 numbers, 3 expected");
  expect_read_error(line("1,2,3,0.5," + R + ",1 nan 3,-1"), at, "t[1] is not finite");
  expect_read_error(line("1,2,3,0.5,1 0 0 0 inf 0 0 0 1,1 2 3,-1"), at, "R[4] is not finite");
  expect_read_error(line("1,2,3,NaN," + R + ",1 2 3,-1"), at, "score is not finite");
  expect_read_error(line("1,2,3,0.5," + R + ",1 2 3,-inf"), at, "time is not finite");
  expect_read_error(line("a,2,3,0.5," + R + ",1 2 3,-1"), at, "scene_id: 'a' is not an integer");
  expect_read_error(line("1,2.5,3,0.5," + R + ",1 2 3,-1"), at, "im_id: '2.5' is not an integer");
  expect_read_error(line("1,2,-3,0.5," + R + ",1 2 3,-1"), at, "obj_id is negative (-3)");
  expect_read_error(line("1,99999999999,3,0.5," + R + ",1 2 3,-1"), at, "im_id: '99999999999' is out of range");
  expect_read_error(line("1,2,3,0.5x," + R + ",1 2 3,-1"), at, "score: '0.5x' is not a number");
  expect_read_error(line("1,2,3,1e999," + R + ",1 2 3,-1"), at, "score: '1e999' is out of range");
  expect_read_error(line("1,2,3,," + R + ",1 2 3,-1"), at, "score is empty");
  expect_read_error(line("1,2,3,0.5,1 0 0 0 1 0 0 0 2,1 2 3,-1"), at, "R is not a rotation within 0.05");
}

TEST(BopResults, AMissedDetectionIsIdentityAtTheCameraOnly) {
  const std::vector<BopResult> results = read_text(std::string(kHeader) + "2,3,9,0.9,1 0 0 0 1 0 0 0 1,0 0 0,-1\n" +
                                                   "2,3,9,0.9,1 0 0 0 1 0 0 0 1,0 0 500,-1\n" +
                                                   "2,3,9,0.9,0 -1 0 1 0 0 0 0 1,0 0 0,-1\n");
  EXPECT_TRUE(is_missed_detection(results[0]));
  EXPECT_FALSE(is_missed_detection(results[1]));  // identity, but in front of the camera
  EXPECT_FALSE(is_missed_detection(results[2]));  // at the camera, but turned
}

TEST(BopResults, WriterRejectsWhatReaderWouldBeforeWritingAnything) {
  std::vector<BopResult> results(3);
  results[2].pose.R[0][0] = 2.0;
  std::ostringstream out;
  expect_error([&] { write_bop_results(out, results, "out.csv"); }, "out.csv: results[2]: ", "R is not a rotation");
  EXPECT_TRUE(out.str().empty());
  results[2] = {};
  results[1].pose.t.z = std::numeric_limits<double>::quiet_NaN();
  expect_error([&] { write_bop_results(out, results, "out.csv"); }, "out.csv: results[1]: ", "t[2] is not finite");
  results[1] = {};
  results[0].scene_id = -1;
  expect_error([&] { write_bop_results(out, results, "out.csv"); }, "out.csv: results[0]: ", "scene_id is negative");
}

class BopResultsFileTest : public ::testing::Test {
 protected:
  size_t entries() const { return size_t(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{})); }

  testing::ScratchDir scratch_{"posefree_bop_results"};
  const fs::path dir_ = scratch_.path();
};

std::string file_contents(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST_F(BopResultsFileTest, RoundTripIsExactAndLeavesNoTemporary) {
  std::mt19937 rng(3);
  const std::vector<BopResult> written = random_results(rng, 50);
  const fs::path path = dir_ / "refined_lmo-test.csv";
  write_bop_results(path, written);
  const std::vector<BopResult> read = read_bop_results(path);
  ASSERT_EQ(read.size(), written.size());
  for (size_t i = 0; i < read.size(); ++i) expect_same(read[i], written[i]);
  EXPECT_EQ(entries(), 1u);  // no .tmp left beside it
}

TEST_F(BopResultsFileTest, ReplacesExistingFileAndLeavesNoTemporary) {
  const fs::path path = dir_ / "results.csv";
  std::ofstream(path) << "old contents\n";
  std::mt19937 rng(5);
  const std::vector<BopResult> results = random_results(rng, 10);
  write_bop_results(path, results);
  EXPECT_EQ(file_contents(path), write_text(results));
  EXPECT_EQ(entries(), 1u);
}

TEST_F(BopResultsFileTest, InvalidResultsLeaveExistingFileUntouched) {
  const fs::path path = dir_ / "results.csv";
  std::ofstream(path) << "old contents\n";
  std::vector<BopResult> results(2);
  results[1].score = std::numeric_limits<double>::infinity();
  expect_error([&] { write_bop_results(path, results); }, path.string() + ": results[1]: ", "score is not finite");
  EXPECT_EQ(file_contents(path), "old contents\n");
  EXPECT_EQ(entries(), 1u);
}

TEST_F(BopResultsFileTest, MissingFolderThrowsNamingItAndCreatesNothing) {
  const fs::path folder = dir_ / "no_such_folder";
  const fs::path path = folder / "results.csv";
  expect_error([&] { write_bop_results(path, std::vector<BopResult>(1)); }, path.string() + ": ",
               "'" + folder.string() + "' is not an existing folder");
  EXPECT_EQ(entries(), 0u);
}

// A folder in the way makes the final rename fail after PATH.tmp was written: it must go again.
TEST_F(BopResultsFileTest, FailedRenameRemovesTemporary) {
  const fs::path path = dir_ / "results.csv";
  fs::create_directories(path / "inside");
  expect_error([&] { write_bop_results(path, std::vector<BopResult>(1)); }, path.string() + ": ", "cannot replace");
  EXPECT_FALSE(fs::exists(dir_ / "results.csv.tmp"));
  EXPECT_TRUE(fs::is_directory(path / "inside"));
}

TEST_F(BopResultsFileTest, MissingFileThrowsNamingIt) {
  const fs::path path = dir_ / "absent.csv";
  expect_error([&] { read_bop_results(path); }, path.string() + ": ", "cannot open");
}

TEST_F(BopResultsFileTest, FileErrorsNameThePath) {
  const fs::path path = dir_ / "bad.csv";
  std::ofstream(path) << kHeader << kBopLine << "\r\n" << "1,2,3\r\n";
  expect_error([&] { read_bop_results(path); }, path.string() + ":3: ", "found 3 fields");
}

}  // namespace
}  // namespace posefree
