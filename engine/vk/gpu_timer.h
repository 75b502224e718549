// Device-side timing of the passes inside one submission, from timestamps the queue writes as it
// reaches each mark. Wall-clock timers around submit_and_wait can only time whole submissions;
// these split one (render vs reductions vs state composition) without adding submissions.
#pragma once

#include <string>
#include <vector>

#include "engine/vk/context.h"

namespace posefree::vulkan {

class GpuTimer {
 public:
  // `phases` names what the time between two marks is spent on (mark(cmd, p) closes phase p).
  GpuTimer(const Context& ctx, std::vector<std::string> phases, int max_marks = 64);

  // Call first in a submission: resets the pool and writes the opening timestamp.
  void begin(const vk::raii::CommandBuffer& cmd);
  // Closes phase `phase`: the time since the previous mark (once all earlier commands finished).
  void mark(const vk::raii::CommandBuffer& cmd, int phase);
  // After the submission completed: adds its intervals to the phase totals.
  void collect();

  const std::vector<std::string>& phases() const { return phases_; }
  double seconds(int phase) const { return totals_.at(phase); }
  void clear_totals();

 private:
  const Context& ctx_;
  std::vector<std::string> phases_;
  std::vector<double> totals_;
  std::vector<int> marked_phases_;  // phase of each mark after the opening one, this submission
  int max_marks_;
  double period_ns_;
  vk::raii::QueryPool pool_{nullptr};
};

}  // namespace posefree::vulkan
