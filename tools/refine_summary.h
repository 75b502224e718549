// The table `posefree refine` prints when it ends: per object and for all poses, the mean IoU
// before and after, Proj.2D@5px where there is ground truth, the mean steps taken and the cost
// per pose and step; also returned as the JSON of --summary.
#pragma once

#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "envs/bop_dataset.h"
#include "envs/episode_source.h"
#include "envs/search_refiner.h"

namespace posefree::cli {

// Prints the table of `refined` (one result per start; seconds_of: each pose's share of its
// batch's wall time) and returns it as {"method", "steps", "objects": {id: row}, "all": row}.
nlohmann::json print_refine_summary(const BopDataset& dataset, std::span<const EpisodeStart> starts,
                                    std::span<const SearchResult> refined, std::span<const double> seconds_of,
                                    const std::string& method, int steps);

}  // namespace posefree::cli
