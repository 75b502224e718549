// RUN/metrics.jsonl: one JSON object per training iteration (train/trainer.h's IterationMetrics),
// appended as the run goes, so a crashed or stopped run keeps every finished iteration.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>

#include "train/trainer.h"

namespace posefree {

nlohmann::json to_json(const IterationMetrics& m);

// Keeps the lines of iterations <= `iteration` (a resumed run continues from its checkpoint's
// iteration) and returns the last one kept (null when none; a missing log is left missing). A
// last line that is not JSON (a write a kill cut short) is dropped; throws std::invalid_argument
// naming the file and line for any other.
nlohmann::json trim_metrics_log(const std::filesystem::path& path, int iteration);

}  // namespace posefree
