#pragma once
// parallel_for: the engine's CPU loops over many independent items (hypotheses of the CPU
// rasteriser, vertices of the diameter search) on plain std::threads. Not OpenMP: GCC's libgomp
// is not instrumented for ThreadSanitizer, whose run of the suite (tools/test.sh --tsan) would
// otherwise report every OpenMP barrier as a race.

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace posefree {

// Worker count for `requested` threads: `requested` when positive, else the hardware's.
inline int worker_threads(int requested) {
  if (requested > 0) return requested;
  return std::max(1, int(std::thread::hardware_concurrency()));
}

// Calls body(worker, i) for every i in [0, count) on `threads` workers (worker in [0, threads)),
// handing out items `chunk` at a time as workers become free (items may differ in cost). The
// first exception a body throws is rethrown here after every worker has stopped.
template <typename Body>
void parallel_for(size_t count, int threads, size_t chunk, Body&& body) {
  chunk = std::max<size_t>(chunk, 1);
  const int workers = int(std::min<size_t>(size_t(worker_threads(threads)), (count + chunk - 1) / chunk));
  if (workers <= 1) {
    for (size_t i = 0; i < count; ++i) body(0, i);
    return;
  }
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto work = [&](int worker) {
    try {
      for (size_t begin; !failed.load(std::memory_order_relaxed) && (begin = next.fetch_add(chunk)) < count;)
        for (size_t i = begin, end = std::min(count, begin + chunk); i < end; ++i) body(worker, i);
    } catch (...) {
      std::lock_guard lock(error_mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(size_t(workers - 1));
  for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
  work(0);
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace posefree
