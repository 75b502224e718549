// A one-line progress bar with rate and ETA on stderr, redrawn at most a few times a second.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

namespace posefree {

class Progress {
 public:
  // time_limit_s > 0: the work stops by then whatever is left (a training run's minutes), so the
  // ETA is the sooner of the two. shown = false draws nothing (a rank other than 0).
  Progress(std::string label, size_t total, double time_limit_s = 0, bool shown = true)
      : label_(std::move(label)), total_(total), time_limit_s_(time_limit_s), shown_(shown) {}
  ~Progress() { finish(); }

  void advance(size_t n = 1) {
    done_ += n;
    if (!shown_) return;
    const auto now = Clock::now();
    if (done_ < total_ && now - last_draw_ < std::chrono::milliseconds(250)) return;
    last_draw_ = now;
    draw(now);
  }
  void finish() {
    if (finished_ || !shown_) return;
    finished_ = true;
    draw(Clock::now());
    std::fputc('\n', stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  void draw(Clock::time_point now) const {
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
    double eta = rate > 0 ? (total_ - done_) / rate : 0.0;
    if (time_limit_s_ > 0) eta = std::max(0.0, std::min(eta, time_limit_s_ - elapsed));
    const int width = 30;
    const int filled = total_ ? int(width * double(done_) / total_) : width;
    // Slow work (a training iteration takes tens of seconds) reads better as seconds per item.
    char speed[32];
    if (rate >= 1.0 || rate == 0.0) std::snprintf(speed, sizeof speed, "%.1f/s", rate);
    else std::snprintf(speed, sizeof speed, "%.1f s each", 1.0 / rate);
    std::fprintf(stderr, "\r%s [%s%s] %zu/%zu  %s  ETA %s ", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(), done_,
                 total_, speed, format_duration(eta).c_str());
    std::fflush(stderr);
  }

  static std::string format_duration(double seconds) {
    const long s = std::lround(seconds);
    char out[32];
    if (s < 60) std::snprintf(out, sizeof out, "%lds", s);
    else if (s < 3600) std::snprintf(out, sizeof out, "%ldm%02lds", s / 60, s % 60);
    else std::snprintf(out, sizeof out, "%ldh%02ldm", s / 3600, (s % 3600) / 60);
    return out;
  }

  std::string label_;
  size_t total_, done_ = 0;
  double time_limit_s_ = 0;
  bool shown_ = true, finished_ = false;
  Clock::time_point start_ = Clock::now(), last_draw_{};
};

}  // namespace posefree
