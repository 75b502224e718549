// The priority replay (train/replay.h): the probability formula, sampling frequencies, updates,
// the ring, determinism, checkpoint state and bad input.
#include "train/replay.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace posefree::rl {
namespace {

TEST(PriorityReplay, ProbabilitiesFollowTheFormula) {
  PriorityReplay r(4, /*alpha=*/1.0, /*epsilon=*/0.0);
  const std::vector<double> p{1, 3};
  EXPECT_EQ(r.add(p), (std::vector<size_t>{0, 1}));
  EXPECT_NEAR(r.probability(0), 0.25, 1e-12);  // 1 / (1 + 3)
  EXPECT_NEAR(r.probability(1), 0.75, 1e-12);  // 3 / (1 + 3)

  // alpha 0.5, epsilon 1: weights (0 + 1)^0.5 = 1 and (3 + 1)^0.5 = 2 -> 1/3, 2/3.
  PriorityReplay s(3, 0.5, 1.0);
  const std::vector<double> q{0, 3};
  s.add(q);
  EXPECT_NEAR(s.probability(0), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(s.probability(1), 2.0 / 3.0, 1e-12);
}

// Frequencies over 100k draws within 0.01 of the probability (about 7 standard deviations).
void expect_frequencies(PriorityReplay& r, const std::vector<double>& expected) {
  const size_t n = 100000;
  std::vector<size_t> counts(expected.size(), 0);
  for (size_t slot : r.sample(n)) {
    ASSERT_LT(slot, expected.size());
    ++counts[slot];
  }
  for (size_t i = 0; i < expected.size(); ++i)
    EXPECT_NEAR(double(counts[i]) / n, expected[i], 0.01) << "slot " << i;
}

TEST(PriorityReplay, SamplingFrequenciesMatchAndUpdateChangesThem) {
  PriorityReplay r(5, 1.0, 0.0, /*seed=*/7);  // 5 slots: the tree has 8 leaves, 3 never filled
  const std::vector<double> p{1, 2, 3, 4};     // sum 10 -> 0.1, 0.2, 0.3, 0.4
  r.add(p);
  for (size_t i = 0; i < 4; ++i) EXPECT_NEAR(r.probability(i), 0.1 * double(i + 1), 1e-12);
  expect_frequencies(r, {0.1, 0.2, 0.3, 0.4});

  // Slots 0 and 3 to 6 and 0: weights (6, 2, 3, 0), sum 11.
  const std::vector<size_t> slots{0, 3};
  const std::vector<double> np{6, 0};
  r.update(slots, np);
  EXPECT_NEAR(r.probability(0), 6.0 / 11.0, 1e-12);
  EXPECT_NEAR(r.probability(3), 0.0, 1e-12);
  expect_frequencies(r, {6.0 / 11, 2.0 / 11, 3.0 / 11, 0.0});
}

TEST(PriorityReplay, ZeroPriorityStaysReachableThroughEpsilon) {
  PriorityReplay r(2, 1.0, 1.0);  // weights (0 + 1, 1 + 1) -> 1/3, 2/3
  const std::vector<double> p{0, 1};
  r.add(p);
  EXPECT_NEAR(r.probability(0), 1.0 / 3.0, 1e-12);
}

TEST(PriorityReplay, RingOverwritesOldestFirst) {
  PriorityReplay r(3, 1.0, 0.0);
  EXPECT_EQ(r.capacity(), 3u);
  EXPECT_EQ(r.size(), 0u);
  const std::vector<double> a{1, 1};
  EXPECT_EQ(r.add(a), (std::vector<size_t>{0, 1}));
  EXPECT_EQ(r.size(), 2u);
  const std::vector<double> b{2, 4};  // slot 2, then the oldest (slot 0) is overwritten
  EXPECT_EQ(r.add(b), (std::vector<size_t>{2, 0}));
  EXPECT_EQ(r.size(), 3u);
  EXPECT_EQ(r.capacity(), 3u);
  // Priorities now (4, 1, 2), sum 7.
  EXPECT_NEAR(r.probability(0), 4.0 / 7.0, 1e-12);
  EXPECT_NEAR(r.probability(1), 1.0 / 7.0, 1e-12);
  EXPECT_NEAR(r.probability(2), 2.0 / 7.0, 1e-12);
  const std::vector<double> c{1};
  EXPECT_EQ(r.add(c), (std::vector<size_t>{1}));  // next oldest
  EXPECT_EQ(r.size(), 3u);
}

TEST(PriorityReplay, SameSeedSameSamples) {
  const std::vector<double> p{0.5, 2, 1, 3, 0.1};
  PriorityReplay a(8, 0.6, 1e-3, 42), b(8, 0.6, 1e-3, 42), c(8, 0.6, 1e-3, 43);
  a.add(p);
  b.add(p);
  c.add(p);
  const std::vector<size_t> sa = a.sample(200);
  EXPECT_EQ(sa, b.sample(200));
  EXPECT_NE(sa, c.sample(200));
}

TEST(PriorityReplay, StateRestoreContinuesExactly) {
  const std::vector<double> p{0.5, 2, 1, 3}, more{0.1, 7};
  PriorityReplay a(4, 0.6, 1e-3, 9);
  a.add(p);
  a.add(more);  // wraps: overwrites slots 0 and 1
  a.sample(17);  // advance the RNG
  const PriorityReplay::State st = a.state();
  EXPECT_EQ(st.size, 4u);
  EXPECT_EQ(st.next, 2u);
  EXPECT_EQ(st.priorities, (std::vector<double>{0.1, 7, 1, 3}));

  PriorityReplay b(4, 0.6, 1e-3, /*seed=*/12345);  // a different seed: restore replaces it
  b.restore(st);
  EXPECT_EQ(b.size(), 4u);
  for (size_t i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(b.probability(i), a.probability(i));
  EXPECT_EQ(a.sample(100), b.sample(100));
  const std::vector<double> q{5};
  EXPECT_EQ(a.add(q), b.add(q));  // the ring position came back too
  EXPECT_EQ(a.sample(50), b.sample(50));

  PriorityReplay wrong(5);
  EXPECT_THROW(wrong.restore(st), std::invalid_argument);  // capacity mismatch
  PriorityReplay::State bad = st;
  bad.rng = "not a state";
  EXPECT_THROW(b.restore(bad), std::invalid_argument);
}

TEST(PriorityReplay, BadInputThrows) {
  EXPECT_THROW(PriorityReplay(0), std::invalid_argument);
  EXPECT_THROW(PriorityReplay(4, -1.0), std::invalid_argument);
  PriorityReplay r(4, 1.0, 0.0);
  EXPECT_THROW(r.sample(1), std::invalid_argument);  // empty
  const std::vector<double> negative{1, -0.5}, nan{std::nan("")},
      inf{std::numeric_limits<double>::infinity()}, too_many(5, 1.0);
  EXPECT_THROW(r.add(negative), std::invalid_argument);
  EXPECT_THROW(r.add(nan), std::invalid_argument);
  EXPECT_THROW(r.add(inf), std::invalid_argument);
  EXPECT_THROW(r.add(too_many), std::invalid_argument);
  EXPECT_EQ(r.size(), 0u);  // a rejected add stores nothing
  const std::vector<double> ok{1, 2};
  r.add(ok);
  const std::vector<size_t> out_of_range{2}, in_range{1}, two{0, 1};
  const std::vector<double> one{1};
  EXPECT_THROW(r.probability(2), std::invalid_argument);  // unfilled
  EXPECT_THROW(r.probability(9), std::invalid_argument);  // beyond capacity
  EXPECT_THROW(r.update(out_of_range, one), std::invalid_argument);
  EXPECT_THROW(r.update(two, one), std::invalid_argument);  // size mismatch
  EXPECT_THROW(r.update(in_range, nan), std::invalid_argument);
  EXPECT_NEAR(r.probability(1), 2.0 / 3.0, 1e-12);  // failed updates changed nothing
}

}  // namespace
}  // namespace posefree::rl
