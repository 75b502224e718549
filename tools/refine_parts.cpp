#include "tools/refine_parts.h"

#include <fstream>
#include <iterator>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"

namespace posefree::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kVersion = 1;

// A pose as 12 numbers: R row-major, then t (mm). nlohmann writes doubles in their shortest
// form that reads back to the same value, so a resumed run's results equal an uninterrupted one's.
json pose_json(const Pose& p) {
  json out = json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.push_back(p.R[c][r]);  // GLM indexes [column][row]
  for (int i = 0; i < 3; ++i) out.push_back(p.t[i]);
  return out;
}

Pose pose_of(const json& j) {
  if (!j.is_array() || j.size() != 12) throw std::invalid_argument("a pose is 12 numbers");
  Pose p;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p.R[c][r] = j.at(size_t(r * 3 + c)).get<double>();
  for (int i = 0; i < 3; ++i) p.t[i] = j.at(size_t(9 + i)).get<double>();
  return p;
}

json starts_json(std::span<const EpisodeStart> starts) {
  json out = json::array();
  for (const EpisodeStart& s : starts) {
    const BopAnnotation& a = *s.annotation;
    out.push_back({a.scene_id, a.im_id, a.obj_id, a.gt_index, pose_json(s.initial)});
  }
  return out;
}

std::optional<json> read_json_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return std::nullopt;
  return j;
}

}  // namespace

RefineParts::RefineParts(const fs::path& out, json run, bool resume) : folder_(out.string() + ".parts") {
  run["version"] = kVersion;
  const fs::path run_file = folder_ / "run.json";
  if (resume && fs::exists(run_file)) {
    const std::optional<json> earlier = read_json_file(run_file);
    if (!earlier || !earlier->is_object())
      throw std::invalid_argument(fmt::format("refine --resume: {} cannot be read; delete {} to start over",
                                              run_file.string(), folder_.string()));
    std::string differ;
    for (const auto& [key, value] : run.items())
      if (!earlier->contains(key) || (*earlier)[key] != value) differ += (differ.empty() ? "" : ", ") + key;
    for (const auto& [key, value] : earlier->items())
      if (!run.contains(key)) differ += (differ.empty() ? "" : ", ") + key;
    if (!differ.empty())
      throw std::invalid_argument(fmt::format(
          "refine --resume: {} was started with other settings ({} differ); run it again without --resume "
          "to start over, or with the earlier settings",
          out.string(), differ));
    return;
  }
  if (resume)
    spdlog::info("refine --resume: no earlier run of {} to resume; starting from the first batch", out.string());
  else if (fs::exists(run_file))
    spdlog::warn("refine: {} holds the finished batches of an interrupted run; starting over (add --resume to "
                 "continue that run instead)", folder_.string());
  fs::remove_all(folder_);
  fs::create_directories(folder_);
  write_file_atomically(run_file, run.dump(2) + "\n");
}

fs::path RefineParts::batch_file(size_t index) const { return folder_ / fmt::format("batch_{:04d}.json", index); }

std::optional<RefinedBatch> RefineParts::load(size_t index, std::span<const EpisodeStart> starts) const {
  const std::optional<json> j = read_json_file(batch_file(index));
  // Written atomically, so a batch file is whole or absent; one that does not hold these starts
  // (or cannot be read) is refined again.
  if (!j || !j->is_object() || j->value("starts", json()) != starts_json(starts)) return std::nullopt;
  try {
    RefinedBatch batch{.seconds = j->at("seconds").get<double>()};
    for (const json& r : j->at("results")) {
      SearchResult s{.pose = pose_of(r.at("pose")),
                     .iou_initial = r.at("iou_initial").get<double>(),
                     .iou = r.at("iou").get<double>(),
                     .score_initial = r.at("score_initial").get<double>(),
                     .score = r.at("score").get<double>(),
                     .steps = r.at("steps").get<int>(),
                     .renders = r.at("renders").get<int64_t>()};
      for (const json& p : r.at("trajectory")) s.trajectory.push_back(pose_of(p));
      batch.results.push_back(std::move(s));
    }
    if (batch.results.size() != starts.size()) return std::nullopt;
    return batch;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

void RefineParts::save(size_t index, std::span<const EpisodeStart> starts, const RefinedBatch& batch) const {
  json results = json::array();
  for (const SearchResult& s : batch.results) {
    json trajectory = json::array();
    for (const Pose& p : s.trajectory) trajectory.push_back(pose_json(p));
    results.push_back({{"pose", pose_json(s.pose)}, {"iou_initial", s.iou_initial}, {"iou", s.iou},
                       {"score_initial", s.score_initial}, {"score", s.score},
                       {"steps", s.steps}, {"renders", s.renders}, {"trajectory", trajectory}});
  }
  const json j{{"starts", starts_json(starts)}, {"seconds", batch.seconds}, {"results", results}};
  write_file_atomically(batch_file(index), j.dump() + "\n");
}

void RefineParts::remove() const { fs::remove_all(folder_); }

}  // namespace posefree::cli
