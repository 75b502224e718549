// RUN/metrics.jsonl: one JSON object per training iteration (train/iteration_metrics.h),
// appended as the run goes, so a crashed or stopped run keeps every finished iteration. Keys
// follow CleanRL's names where it has one (global_step, charts/SPS, charts/episodic_return,
// losses/policy_loss, losses/value_loss, losses/entropy, losses/approx_kl, losses/clipfrac), so
// runs compare with other tools' logs; the rest are grouped the same way (charts/, losses/,
// imitation/, vtrace/, time/, distributed/, eval/). "iteration" and "phase" stand alone.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>

#include "train/iteration_metrics.h"

namespace posefree {

nlohmann::json to_json(const IterationMetrics& m);

// A line written by posefree before the keys above (flat names such as "samples_per_s" and a
// nested "heldout") in today's keys; a line in today's keys comes back as it is.
nlohmann::json upgrade_metrics_line(const nlohmann::json& line);

// Keeps the lines of iterations <= `iteration` (a resumed run continues from its checkpoint's
// iteration), in today's keys (upgrade_metrics_line), and returns the last one kept (null when
// none; a missing log is left missing). A last line that is not JSON (a write a kill cut short)
// is dropped; throws std::invalid_argument naming the file and line for any other.
nlohmann::json trim_metrics_log(const std::filesystem::path& path, int iteration);

// The validation evaluations logged in `path` (a resumed run's early stopping carries on from
// them); none for a missing log or a run without a validation block.
ValidationProgress validation_progress(const std::filesystem::path& path);

}  // namespace posefree
