// Prioritised replay over fixed slots (Schaul et al. 2016, proportional variant) for PFRL's
// off-policy value updates. It only tracks slots and priorities: the trainer keeps the stored
// segments and maps slots to them itself.
#pragma once

#include <cstdint>
#include <random>
#include <span>
#include <string>
#include <vector>

namespace posefree::rl {

class PriorityReplay {
 public:
  // `capacity` slots; the sampling probability of filled slot i is
  // (p_i + epsilon)^alpha / sum_j (p_j + epsilon)^alpha. epsilon keeps zero-priority items
  // reachable; alpha = 0 is uniform. If every weight is 0 (epsilon = 0, all p = 0) sampling is
  // uniform over the filled slots. Throws std::invalid_argument for capacity 0, a negative or
  // non-finite alpha or epsilon.
  PriorityReplay(size_t capacity, double alpha = 0.6, double epsilon = 1e-3, uint64_t seed = 0);

  // Stores items with these priorities in the next slots, oldest overwritten first (ring); returns
  // their slots. At most capacity() at once (more would overwrite slots this call returns).
  std::vector<size_t> add(std::span<const double> priorities);
  // `count` filled slots drawn with replacement in proportion to their probabilities (sum-tree
  // descent, O(log capacity) each). Throws when the replay is empty.
  std::vector<size_t> sample(size_t count);
  // New priorities for filled slots (after they were used); duplicates: the last one wins.
  void update(std::span<const size_t> slots, std::span<const double> priorities);
  double probability(size_t slot) const;  // of a filled slot
  size_t size() const { return size_; }
  size_t capacity() const { return capacity_; }

  // For checkpoints: priorities (capacity() of them, 0 for unfilled slots), ring position, fill
  // and the RNG state as text. restore() throws on a capacity mismatch or an inconsistent state.
  struct State {
    std::vector<double> priorities;
    size_t next = 0, size = 0;
    std::string rng;
  };
  State state() const;
  void restore(const State& s);

 private:
  void set_leaf(size_t slot, double priority);  // stores p and refreshes the tree path
  void rebuild();
  double weight(double priority) const;
  double total() const { return tree_[1]; }
  double uniform01();  // [0, 1), from the raw engine so the stream is the same on every platform
  void check_filled(size_t slot, const char* fn) const;

  size_t capacity_, leaves_;  // leaves_: capacity rounded up to a power of two
  double alpha_, epsilon_;
  std::vector<double> priorities_;  // raw p_i, capacity_
  std::vector<double> tree_;        // 2 * leaves_; node k = tree_[2k] + tree_[2k+1], leaves at leaves_ + i
  size_t next_ = 0, size_ = 0;
  std::mt19937_64 rng_;
};

}  // namespace posefree::rl
