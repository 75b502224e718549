// The finished batches of a `posefree refine` run, kept on disk so that a run interrupted at any
// moment and started again with --resume redoes none of them (docs/reliability.md). The folder
// OUT.parts/ holds run.json (what decides the run's results: its options and the files it reads)
// and one batch_NNNN.json per finished batch (its starts and its results, doubles written so that
// they read back exactly), each written atomically. It is removed once the results files are
// written, so a finished run leaves only those.
#pragma once

#include <filesystem>
#include <optional>
#include <span>
#include <vector>

#include <nlohmann/json.hpp>

#include "envs/episode_source.h"
#include "envs/search_refiner.h"

namespace posefree::cli {

// One refined batch: a result per start, and the wall time it took.
struct RefinedBatch {
  std::vector<SearchResult> results;
  double seconds = 0;
};

class RefineParts {
 public:
  // The parts folder of results file `out`, for a run described by `run`. With `resume`, the
  // batches of an earlier run are kept if its run.json equals `run` (else std::invalid_argument
  // names the keys that differ); without it any earlier folder is emptied first.
  RefineParts(const std::filesystem::path& out, nlohmann::json run, bool resume);

  // Batch `index` as an earlier run finished it, if it did and its starts are exactly `starts`.
  std::optional<RefinedBatch> load(size_t index, std::span<const EpisodeStart> starts) const;
  // Records batch `index` atomically.
  void save(size_t index, std::span<const EpisodeStart> starts, const RefinedBatch& batch) const;
  // Deletes the folder (after the results are written).
  void remove() const;

  const std::filesystem::path& folder() const { return folder_; }

 private:
  std::filesystem::path batch_file(size_t index) const;
  std::filesystem::path folder_;
};

}  // namespace posefree::cli
