// A one-line progress bar with rate and ETA on stderr, redrawn at most a few times a second.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace posefree {

class Progress {
 public:
  Progress(std::string label, size_t total) : label_(std::move(label)), total_(total) {}
  ~Progress() { finish(); }

  void advance(size_t n = 1) {
    done_ += n;
    const auto now = Clock::now();
    if (done_ < total_ && now - last_draw_ < std::chrono::milliseconds(250)) return;
    last_draw_ = now;
    draw(now);
  }
  void finish() {
    if (finished_) return;
    finished_ = true;
    draw(Clock::now());
    std::fputc('\n', stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  void draw(Clock::time_point now) const {
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
    const double eta = rate > 0 ? (total_ - done_) / rate : 0.0;
    const int width = 30;
    const int filled = total_ ? int(width * double(done_) / total_) : width;
    std::fprintf(stderr, "\r%s [%s%s] %zu/%zu  %.1f/s  ETA %.0fs ", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(), done_,
                 total_, rate, eta);
    std::fflush(stderr);
  }

  std::string label_;
  size_t total_, done_ = 0;
  bool finished_ = false;
  Clock::time_point start_ = Clock::now(), last_draw_{};
};

}  // namespace posefree
