#include "train/replay.h"
#include "engine/text.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace posefree::rl {
namespace {

void check_priority(double p, const char* fn) {
  require(std::isfinite(p) && p >= 0.0,
          std::string(fn) + ": priorities must be finite and >= 0, got " + std::to_string(p));
}

}  // namespace

PriorityReplay::PriorityReplay(size_t capacity, double alpha, double epsilon, uint64_t seed)
    : capacity_(capacity), alpha_(alpha), epsilon_(epsilon), rng_(seed) {
  require(capacity > 0, "PriorityReplay: capacity must be > 0");
  require(std::isfinite(alpha) && alpha >= 0.0,
          "PriorityReplay: alpha must be finite and >= 0, got " + std::to_string(alpha));
  require(std::isfinite(epsilon) && epsilon >= 0.0,
          "PriorityReplay: epsilon must be finite and >= 0, got " + std::to_string(epsilon));
  leaves_ = std::bit_ceil(capacity);
  priorities_.assign(capacity_, 0.0);
  tree_.assign(2 * leaves_, 0.0);
}

double PriorityReplay::weight(double priority) const {
  return std::pow(priority + epsilon_, alpha_);
}

void PriorityReplay::set_leaf(size_t slot, double priority) {
  priorities_[slot] = priority;
  size_t k = leaves_ + slot;
  tree_[k] = weight(priority);
  // Re-sum the children rather than adding a difference, so rounding never accumulates.
  for (k /= 2; k >= 1; k /= 2) tree_[k] = tree_[2 * k] + tree_[2 * k + 1];
}

void PriorityReplay::rebuild() {
  std::fill(tree_.begin(), tree_.end(), 0.0);
  for (size_t i = 0; i < size_; ++i) tree_[leaves_ + i] = weight(priorities_[i]);
  for (size_t k = leaves_ - 1; k >= 1; --k) tree_[k] = tree_[2 * k] + tree_[2 * k + 1];
}

double PriorityReplay::uniform01() {
  // std::uniform_real_distribution is implementation-defined; 53 raw bits are not.
  return static_cast<double>(rng_() >> 11) * 0x1.0p-53;
}

void PriorityReplay::check_filled(size_t slot, const char* fn) const {
  // The ring fills slots 0, 1, ... in order, so the filled ones are exactly [0, size).
  require(slot < size_, std::string(fn) + ": slot " + std::to_string(slot) +
                            " is not filled (size " + std::to_string(size_) + ", capacity " +
                            std::to_string(capacity_) + ")");
}

std::vector<size_t> PriorityReplay::add(std::span<const double> priorities) {
  require(priorities.size() <= capacity_,
          "PriorityReplay::add: " + std::to_string(priorities.size()) +
              " items exceed the capacity " + std::to_string(capacity_));
  for (double p : priorities) check_priority(p, "PriorityReplay::add");  // all or nothing
  std::vector<size_t> slots;
  slots.reserve(priorities.size());
  for (double p : priorities) {
    slots.push_back(next_);
    set_leaf(next_, p);
    next_ = (next_ + 1) % capacity_;
    if (size_ < capacity_) ++size_;
  }
  return slots;
}

std::vector<size_t> PriorityReplay::sample(size_t count) {
  require(size_ > 0, "PriorityReplay::sample: the replay is empty");
  std::vector<size_t> out;
  out.reserve(count);
  const double sum = total();
  for (size_t j = 0; j < count; ++j) {
    if (!(sum > 0.0)) {  // every weight is 0: no preference, draw uniformly
      out.push_back(std::min(size_ - 1, static_cast<size_t>(uniform01() * double(size_))));
      continue;
    }
    double u = uniform01() * sum;
    size_t k = 1;
    while (k < leaves_) {
      const double left = tree_[2 * k];
      // Rounding can push u past the left mass into an empty right subtree: stay left then.
      if (u < left || tree_[2 * k + 1] <= 0.0) {
        k = 2 * k;
      } else {
        u -= left;
        k = 2 * k + 1;
      }
    }
    out.push_back(k - leaves_);
  }
  return out;
}

void PriorityReplay::update(std::span<const size_t> slots, std::span<const double> priorities) {
  require(slots.size() == priorities.size(),
          "PriorityReplay::update: " + std::to_string(slots.size()) + " slots but " +
              std::to_string(priorities.size()) + " priorities");
  for (size_t i = 0; i < slots.size(); ++i) {  // validate everything before changing anything
    check_filled(slots[i], "PriorityReplay::update");
    check_priority(priorities[i], "PriorityReplay::update");
  }
  for (size_t i = 0; i < slots.size(); ++i) set_leaf(slots[i], priorities[i]);
}

double PriorityReplay::probability(size_t slot) const {
  check_filled(slot, "PriorityReplay::probability");
  const double sum = total();
  return sum > 0.0 ? tree_[leaves_ + slot] / sum : 1.0 / double(size_);
}

PriorityReplay::State PriorityReplay::state() const {
  std::ostringstream rng;
  rng << rng_;
  return State{priorities_, next_, size_, rng.str()};
}

void PriorityReplay::restore(const State& s) {
  require(s.priorities.size() == capacity_,
          "PriorityReplay::restore: state has " + std::to_string(s.priorities.size()) +
              " slots, this replay " + std::to_string(capacity_));
  require(s.size <= capacity_ && s.next < capacity_ && (s.size == capacity_ || s.next == s.size),
          "PriorityReplay::restore: inconsistent ring position " + std::to_string(s.next) +
              " and size " + std::to_string(s.size));
  for (double p : s.priorities) check_priority(p, "PriorityReplay::restore");
  std::mt19937_64 rng;
  std::istringstream in(s.rng);
  in >> rng;
  require(!in.fail(), "PriorityReplay::restore: unreadable RNG state");
  priorities_ = s.priorities;
  next_ = s.next;
  size_ = s.size;
  rng_ = rng;
  rebuild();
}

}  // namespace posefree::rl
