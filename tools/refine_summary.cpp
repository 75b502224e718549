#include "tools/refine_summary.h"

#include <algorithm>
#include <map>

#include <fmt/format.h>

#include "envs/pose_metrics.h"

namespace posefree::cli {
namespace {

// Per-object accumulators of the printed summary.
struct Summary {
  int n = 0;
  int with_gt = 0;  // poses with ground truth: Proj.2D's denominator
  double iou0 = 0, iou = 0, proj0 = 0, proj = 0, steps = 0, seconds = 0, renders = 0;
};

// Means per pose; the cost per pose and per step asked for (the test-time budget of a method).
// Proj.2D is null without ground truth.
nlohmann::json to_json(const Summary& s, int steps) {
  const double per_step = double(std::max(1, steps)) * s.n;
  const auto percent = [&](double count) -> nlohmann::json {
    if (s.with_gt == 0) return nullptr;
    return 100 * count / s.with_gt;
  };
  return {{"poses", s.n}, {"iou_initial", s.iou0 / s.n}, {"iou", s.iou / s.n},
          {"proj2d_5px_initial", percent(s.proj0)}, {"proj2d_5px", percent(s.proj)},
          {"mean_steps", s.steps / s.n}, {"ms_per_pose_per_step", 1000 * s.seconds / per_step},
          {"renders_per_pose_per_step", s.renders / per_step}};
}

}  // namespace

nlohmann::json print_refine_summary(const BopDataset& dataset, std::span<const EpisodeStart> starts,
                                    std::span<const SearchResult> refined, std::span<const double> seconds_of,
                                    const std::string& method, int steps) {
  std::map<int, Summary> summary;
  std::map<int, ModelPoints> models;
  for (size_t i = 0; i < starts.size(); ++i) {
    const BopAnnotation& a = *starts[i].annotation;
    Summary& s = summary[a.obj_id];
    ++s.n;
    s.seconds += seconds_of[i];
    s.iou0 += refined[i].iou_initial;
    s.iou += refined[i].iou;
    if (a.has_ground_truth) {
      if (!models.count(a.obj_id)) models.emplace(a.obj_id, ModelPoints::of(dataset.objects().at(a.obj_id)));
      const auto points = models.at(a.obj_id).points();
      const Intrinsics& K = dataset.image_of(a).K;
      ++s.with_gt;
      s.proj0 += proj2d_error(points, starts[i].initial, a.pose, K) < 5.0;
      s.proj += proj2d_error(points, refined[i].pose, a.pose, K) < 5.0;
    }
    s.steps += refined[i].steps;
    s.renders += double(refined[i].renders);
  }

  fmt::print("\n{:>6} {:>6} {:>17} {:>22} {:>10} {:>13} {:>14}\n", "object", "poses", "mean IoU",
             "Proj.2D@5px (%)", "mean steps", "ms/pose/step", "renders/pose/step");
  Summary all;
  const auto row = [&](const std::string& name, const Summary& s) {
    const double per_step = double(std::max(1, steps)) * s.n;
    // Without ground truth there is no Proj.2D: a dash.
    const auto percent = [&](double count) {
      return s.with_gt > 0 ? fmt::format("{:.1f}", 100 * count / s.with_gt) : std::string("-");
    };
    fmt::print("{:>6} {:>6} {:>7.3f} -> {:>6.3f} {:>9} -> {:>9} {:>10.1f} {:>13.2f} {:>14.1f}\n", name, s.n,
               s.iou0 / s.n, s.iou / s.n, percent(s.proj0), percent(s.proj), s.steps / s.n,
               1000 * s.seconds / per_step, s.renders / per_step);
  };
  nlohmann::json json{{"method", method}, {"steps", steps}, {"objects", nlohmann::json::object()}};
  for (const auto& [obj_id, s] : summary) {
    row(std::to_string(obj_id), s);
    json["objects"][std::to_string(obj_id)] = to_json(s, steps);
    all.n += s.n, all.with_gt += s.with_gt, all.iou0 += s.iou0, all.iou += s.iou, all.proj0 += s.proj0, all.proj += s.proj,
        all.steps += s.steps, all.seconds += s.seconds, all.renders += s.renders;
  }
  row("all", all);
  json["all"] = to_json(all, steps);
  return json;
}

}  // namespace posefree::cli
