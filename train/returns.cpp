#include "train/returns.h"
#include "engine/text.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace posefree::rl {
namespace {

void require_size(size_t actual, size_t expected, const char* fn, const char* name) {
  require(actual == expected, std::string(fn) + ": " + name + " has " + std::to_string(actual) +
                                  " elements, expected " + std::to_string(expected));
}

bool unit_interval(float x) { return std::isfinite(x) && x >= 0.0f && x <= 1.0f; }

}  // namespace

void gae(const RolloutView& r, float gamma, float lambda, std::span<float> advantages,
         std::span<float> returns) {
  require(r.T >= 0 && r.B > 0, "gae: need T >= 0 and B > 0, got T = " + std::to_string(r.T) +
                                   ", B = " + std::to_string(r.B));
  require(unit_interval(gamma), "gae: gamma must be in [0, 1], got " + std::to_string(gamma));
  require(unit_interval(lambda), "gae: lambda must be in [0, 1], got " + std::to_string(lambda));
  const size_t T = static_cast<size_t>(r.T), B = static_cast<size_t>(r.B), n = T * B;
  require_size(r.rewards.size(), n, "gae", "rewards");
  require_size(r.terminated.size(), n, "gae", "terminated");
  require_size(r.truncated.size(), n, "gae", "truncated");
  require_size(r.valid.size(), n, "gae", "valid");
  require_size(r.values.size(), n + B, "gae", "values");
  require_size(advantages.size(), n, "gae", "advantages");
  require_size(returns.size(), n, "gae", "returns");

  for (size_t b = 0; b < B; ++b) {
    double next_adv = 0.0;  // A_{t+1}; A_T := 0. Double: long chains of float sums drift.
    for (size_t t = T; t-- > 0;) {
      const size_t i = t * B + b;
      const double v = r.values[i];
      if (!r.valid[i]) {  // reset step: no signal, and it must not leak into step t - 1
        advantages[i] = 0.0f;
        returns[i] = static_cast<float>(v);
        next_adv = 0.0;
        continue;
      }
      const double next_v = r.terminated[i] ? 0.0 : r.values[i + B];
      const double delta = r.rewards[i] + gamma * next_v - v;
      const bool done = r.terminated[i] || r.truncated[i];
      const double adv = delta + (done ? 0.0 : double(gamma) * lambda * next_adv);
      advantages[i] = static_cast<float>(adv);
      returns[i] = static_cast<float>(adv + v);
      next_adv = adv;
    }
  }
}

VtraceResult vtrace(const VtraceSegment& s, const VtraceParams& p) {
  require(unit_interval(p.gamma), "vtrace: gamma must be in [0, 1], got " + std::to_string(p.gamma));
  require(std::isfinite(p.rho_bar) && std::isfinite(p.c_bar) && p.c_bar > 0.0f &&
              p.rho_bar >= p.c_bar,
          "vtrace: need rho_bar >= c_bar > 0, got rho_bar = " + std::to_string(p.rho_bar) +
              ", c_bar = " + std::to_string(p.c_bar));
  const size_t n = s.rewards.size();
  require_size(s.terminated.size(), n, "vtrace", "terminated");
  require_size(s.truncated.size(), n, "vtrace", "truncated");
  require_size(s.valid.size(), n, "vtrace", "valid");
  require_size(s.log_rhos.size(), n, "vtrace", "log_rhos");
  require_size(s.values.size(), n + 1, "vtrace", "values");

  VtraceResult out{std::vector<float>(n), std::vector<float>(n), std::vector<float>(n)};
  double next_corr = 0.0;  // v_{s+1} - V(s_{s+1}); 0 at the segment end: bootstrap from V(s_n)
  for (size_t i = n; i-- > 0;) {
    const double v = s.values[i];
    if (!s.valid[i]) {  // target V itself, so the correction it passes back is 0
      out.targets[i] = static_cast<float>(v);
      next_corr = 0.0;
      continue;
    }
    // Valid steps need a usable ratio; -inf (pi = 0) gives 0 and +inf is clipped, NaN is a bug.
    require(!std::isnan(s.log_rhos[i]), "vtrace: log_rhos[" + std::to_string(i) + "] is NaN");
    const double ratio = std::exp(static_cast<double>(s.log_rhos[i]));
    const double rho = std::min<double>(p.rho_bar, ratio);
    const double c = std::min<double>(p.c_bar, ratio);
    const double next_v = s.terminated[i] ? 0.0 : s.values[i + 1];
    const double delta = rho * (s.rewards[i] + p.gamma * next_v - v);
    const bool done = s.terminated[i] || s.truncated[i];
    const double corr = delta + (done ? 0.0 : p.gamma * c * next_corr);
    out.targets[i] = static_cast<float>(v + corr);
    out.rhos[i] = static_cast<float>(rho);
    out.cs[i] = static_cast<float>(c);
    next_corr = corr;
  }
  return out;
}

}  // namespace posefree::rl
