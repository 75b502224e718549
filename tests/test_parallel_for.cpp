// engine/parallel_for.h: every item once, on the workers asked for, and a body's exception
// reaches the caller after all workers have stopped.
#include "engine/parallel_for.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

namespace posefree {
namespace {

TEST(ParallelFor, VisitsEveryItemOnceWhateverTheThreadsAndChunk) {
  for (int threads : {1, 2, 3, 8})
    for (size_t chunk : {size_t(1), size_t(7), size_t(1000)})
      for (size_t count : {size_t(0), size_t(1), size_t(5), size_t(1001)}) {
        std::vector<std::atomic<int>> visits(count);
        parallel_for(count, threads, chunk, [&](int worker, size_t i) {
          ASSERT_GE(worker, 0);
          ASSERT_LT(worker, threads);
          ++visits[i];
        });
        for (size_t i = 0; i < count; ++i)
          ASSERT_EQ(visits[i].load(), 1) << "item " << i << ", " << threads << " threads, chunk " << chunk;
      }
}

TEST(ParallelFor, ZeroThreadsMeansTheHardwareConcurrency) {
  EXPECT_GE(worker_threads(0), 1);
  EXPECT_EQ(worker_threads(3), 3);
}

TEST(ParallelFor, ExceptionFromABodyReachesTheCallerAndStopsTheRest) {
  // Each item takes at least 50 us, so the other worker alone needs a second for the rest: it
  // stops long before unless the throwing worker is descheduled for most of that second. (With
  // instant items, a worker preempted between claiming item 10 and throwing let the other
  // finish all 100,000 on a loaded machine: this test failed once in CI that way.)
  constexpr size_t kItems = 20000;
  std::atomic<int> done{0};
  EXPECT_THROW(parallel_for(kItems, 2, 1,
                            [&](int, size_t i) {
                              if (i == 10) throw std::runtime_error("item 10 failed");
                              std::this_thread::sleep_for(std::chrono::microseconds(50));
                              ++done;
                            }),
               std::runtime_error);
  EXPECT_LT(done.load(), int(kItems / 2));  // the workers stopped early
}

}  // namespace
}  // namespace posefree
