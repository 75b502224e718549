// posefree eval: BOP-style accuracy of pose estimates (a results CSV) against a dataset's ground
// truth, per object and overall, beside the initial poses; and accuracy versus refinement steps.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "envs/bop_results.h"
#include "envs/bop_targets.h"
#include "envs/evaluation.h"
#include "tools/commands.h"
#include "tools/plot.h"

namespace posefree::cli {
namespace {

struct EvalOptions {
  std::filesystem::path dataset;
  std::string split = "test";
  std::vector<int> objects;
  double min_visib = 0.0;
  std::filesystem::path results, init, steps_dir;
  std::filesystem::path out = "out/eval";
  std::vector<int> symmetric = linemod_symmetric_objects();
  std::string vsd = "auto";  // auto: where every image evaluated has a depth map; on; off
  std::string targets = "auto";  // BOP's test targets: auto (DATASET/test_targets_bop19.json for the test split), a file, none
  std::string device;
};

// BOP's test targets as --targets asks: none for "none", or for "auto" without the file.
std::optional<TargetSet> load_targets(const BopDataset& dataset, const EvalOptions& o) {
  std::filesystem::path path = o.targets;
  if (o.targets == "none") return std::nullopt;
  if (o.targets == "auto") {
    path = o.dataset / "test_targets_bop19.json";
    if (o.split != "test" || !std::filesystem::exists(path)) return std::nullopt;
  }
  TargetSet set = target_set(dataset, read_bop_targets(path));
  spdlog::info("BOP19 recalls over the {} target instances of {} (an instance without an estimate counts as "
               "missed)", set.total(), path.string());
  return set;
}

// The estimates of a results file (`results`, read from `path`), matched to the dataset's
// annotations; with targets, those of target instances alone.
std::vector<EpisodeStart> load_estimates(const BopDataset& dataset, const std::filesystem::path& path,
                                         std::vector<BopResult> results, const std::vector<int>& objects,
                                         const std::optional<TargetSet>& targets) {
  if (!objects.empty())
    std::erase_if(results, [&](const BopResult& r) {
      return std::find(objects.begin(), objects.end(), r.obj_id) == objects.end();
    });
  // Objects without a mesh (LM-O's eggbox and hole puncher in a sample that lacks them) cannot be
  // scored: their rows are skipped with one warning per object, as the dataset skips their
  // annotations.
  std::map<int, size_t> without_mesh;
  std::erase_if(results, [&](const BopResult& r) {
    if (dataset.objects().contains(r.obj_id)) return false;
    ++without_mesh[r.obj_id];
    return true;
  });
  for (const auto& [obj_id, rows] : without_mesh)
    spdlog::warn("{}: object {} has no mesh in the dataset: its {} rows are not scored", path.string(), obj_id, rows);
  std::vector<EpisodeStart> estimates;
  try {
    estimates = starts_from_results(dataset.annotations(), results, Estimates::top_by_score);
  } catch (const BopResultsError& e) {
    throw BopResultsError(path.string() + ": " + e.what());
  }
  if (targets)
    if (const size_t dropped = keep_targets(estimates, *targets))
      spdlog::info("{}: {} estimates of instances that are no test target are not counted", path.string(), dropped);
  return estimates;
}

void print_table(const std::string& title, const AccuracyReport& r) {
  fmt::print("\n{}\n{:>6} {:>5} | {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6} | {:>7} {:>7}\n", title, "object",
             "n", "ADD.02", "ADD.05", "ADD.1", "2D@2", "2D@5", "2D@10", "R deg", "t mm");
  auto row = [](const std::string& name, const Accuracy& a) {
    fmt::print("{:>6} {:>5} | {:>6.1f} {:>6.1f} {:>6.1f} | {:>6.1f} {:>6.1f} {:>6.1f} | {:>7.2f} {:>7.1f}\n",
               name, a.n, a.add[0], a.add[1], a.add[2], a.proj2d[0], a.proj2d[1], a.proj2d[2],
               a.rotation_deg, a.translation_mm);
  };
  for (const auto& [id, a] : r.objects) row(std::to_string(id), a);
  row("all", r.all);
  const Accuracy& a = r.all;
  fmt::print("  per axis (all): mean error x {:.2f} y {:.2f} z {:.2f} cm, azimuth {:.2f} elevation {:.2f} "
             "in-plane {:.2f} deg\n", a.axis_cm[0], a.axis_cm[1], a.axis_cm[2], a.angle_deg[0],
             a.angle_deg[1], a.angle_deg[2]);
  fmt::print("  per axis (all): accuracy x {:.1f} y {:.1f} z {:.1f} % (< 1 cm), azimuth {:.1f} elevation "
             "{:.1f} in-plane {:.1f} % (< 5 deg)\n", a.axis_acc[0], a.axis_acc[1], a.axis_acc[2],
             a.angle_acc[0], a.angle_acc[1], a.angle_acc[2]);
  const std::string over = a.targets == a.n ? "" : fmt::format(", over {} test targets", a.targets);
  if (a.ar_vsd)
    fmt::print("  BOP19 (all{}): AR_VSD {:.3f} AR_MSSD {:.3f} AR_MSPD {:.3f} AR {:.3f}\n", over, *a.ar_vsd, a.ar_mssd,
               a.ar_mspd, a.ar);
  else
    fmt::print("  BOP19 (all{}): AR_MSSD {:.3f} AR_MSPD {:.3f} AR {:.3f} (AR_VSD not computed: it needs the test "
               "images' depth maps; AR is the mean of the two)\n", over, a.ar_mssd, a.ar_mspd, a.ar);
}

void append_csv(std::ostream& csv, const std::string& poses, const AccuracyReport& r) {
  auto row = [&](const std::string& object, const Accuracy& a) {
    const nlohmann::json j = to_json(a);
    csv << poses << ',' << object;
    for (const auto& [key, value] : j.items()) csv << ',' << value.dump();
    csv << '\n';
  };
  for (const auto& [id, a] : r.objects) row(std::to_string(id), a);
  row("all", r.all);
}

// Accuracy after each recorded step of `posefree refine --trajectory-dir`.
nlohmann::json steps_report(const BopDataset& dataset, const EvalOptions& o, const EvalConfig& config,
                            const std::optional<TargetSet>& targets) {
  const int instances = targets ? targets->total() : -1;  // the recalls' denominator (-1: the estimates)
  std::map<int, std::filesystem::path> files;
  const std::regex name(R"(step_(\d+)\.csv)");
  for (const auto& entry : std::filesystem::directory_iterator(o.steps_dir)) {
    std::smatch m;
    const std::string file = entry.path().filename().string();
    if (std::regex_match(file, m, name)) files[std::stoi(m[1])] = entry.path();
  }
  if (files.empty())
    throw std::invalid_argument("eval: " + o.steps_dir.string() + " holds no step_XXX.csv (write them "
                                "with posefree refine --trajectory-dir)");
  const int last = files.rbegin()->first;
  std::set<int> chosen{last};
  for (int s : {0, 5, 10, 20, 50})
    if (files.count(s)) chosen.insert(s);

  nlohmann::json rows = nlohmann::json::array();
  plot::LineChart chart{"Accuracy versus refinement steps", "step", "accuracy (%)", false, false, {}};
  plot::Series add{"ADD(-S) < 0.1 d", {}, {}}, proj{"Proj.2D < 5 px", {}, {}};
  fmt::print("\n{:>5} {:>5} {:>9} {:>9} {:>9} {:>9} {:>14}\n", "step", "n", "ADD.1 %", "2D@5 %",
             "2D@2 %", "R deg", "ms/image/step");
  for (int step : chosen) {
    const std::vector<BopResult> results = read_bop_results(files[step]);
    const auto estimates = load_estimates(dataset, files[step], results, o.objects, targets);
    const Accuracy a = summarize(evaluate_estimates(dataset, estimates, config), config, instances);
    // The files' time is the whole refinement per image; spread over the steps recorded.
    double seconds = 0;
    std::set<std::pair<int, int>> images;
    for (const BopResult& r : results)
      if (r.time_s > 0 && images.insert({r.scene_id, r.im_id}).second) seconds += r.time_s;
    const double ms = images.empty() || last == 0 ? -1 : 1000 * seconds / double(images.size()) / last;
    fmt::print("{:>5} {:>5} {:>9.1f} {:>9.1f} {:>9.1f} {:>9.2f} {:>14.2f}\n", step, a.n, a.add[2], a.proj2d[1],
               a.proj2d[0], a.rotation_deg, ms);
    nlohmann::json row = to_json(a);
    row["step"] = step;
    row["ms_per_image_step"] = ms;
    rows.push_back(row);
    add.x.push_back(step), add.y.push_back(a.add[2]);
    proj.x.push_back(step), proj.y.push_back(a.proj2d[1]);
  }
  chart.series = {add, proj};
  plot::write_chart(chart, o.out / "accuracy_vs_steps.png");
  return rows;
}

// The estimates' errors, with VSD as --vsd asks (a Vulkan device made the first time it is needed).
std::vector<EstimateErrors> errors_of(const BopDataset& dataset, std::span<const EpisodeStart> estimates,
                                      const EvalConfig& config, const EvalOptions& o,
                                      std::optional<vulkan::Context>& ctx) {
  std::vector<EstimateErrors> errors = evaluate_estimates(dataset, estimates, config);
  const bool depth = images_have_depth(dataset, errors);
  if (o.vsd == "on" && !depth)
    throw std::invalid_argument("eval: --vsd on, but not every image evaluated has a depth map (SCENE/depth/IMAGE.png)");
  if (o.vsd == "off" || !depth) return errors;
  if (!ctx) ctx.emplace(vulkan::ContextOptions{.device = o.device});
  add_vsd_errors(*ctx, dataset, errors);
  return errors;
}

void run_eval(const EvalOptions& o) {
  const BopDataset dataset = BopDataset::open(
      {.root = o.dataset, .split = o.split, .objects = o.objects, .min_visib_fract = o.min_visib});
  const EvalConfig config{.symmetric = {o.symmetric.begin(), o.symmetric.end()}};
  std::optional<vulkan::Context> ctx;
  const std::optional<TargetSet> targets = load_targets(dataset, o);
  std::filesystem::create_directories(o.out);
  nlohmann::json metrics;
  std::ostringstream csv;
  csv << "poses,object";
  const nlohmann::json columns = to_json(Accuracy{});  // keys sorted, as in every row
  for (const auto& [key, _] : columns.items()) csv << ',' << key;
  csv << '\n';

  if (!o.results.empty()) {
    const auto estimates = load_estimates(dataset, o.results, read_bop_results(o.results), o.objects, targets);
    const size_t missing = dataset.annotations().size() - estimates.size();
    if (missing > 0)
      spdlog::warn("{} of the dataset's {} object instances (after its filters) have no estimate in {}; "
                   "accuracies are over the {} that do{}", missing, dataset.annotations().size(),
                   o.results.string(), estimates.size(),
                   targets ? " (the BOP19 recalls over the test targets, a target without one missed)" : "");
    const auto errors = errors_of(dataset, estimates, config, o, ctx);
    const AccuracyReport refined = report(errors, config, targets ? &targets->instances : nullptr);
    print_table("Estimates: " + o.results.string(), refined);
    metrics = to_json(refined);
    append_csv(csv, "estimates", refined);

    std::ostringstream per;
    // vsd: the ten errors at tau = 0.05, 0.10, ..., 0.50 d, space-separated (empty without depth maps).
    per << "scene_id,im_id,obj_id,add_mm,adds_mm,proj2d_px,rotation_deg,translation_mm,mssd_mm,mspd_px,vsd\n";
    for (const EstimateErrors& e : errors)
      per << fmt::format("{},{},{},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{}\n", e.annotation->scene_id,
                         e.annotation->im_id, e.annotation->obj_id, e.errors.add_mm, e.errors.adds_mm,
                         e.errors.proj2d_px, e.errors.rotation_deg, e.errors.translation_mm, e.errors.mssd_mm,
                         e.errors.mspd_px, e.vsd ? fmt::format("{:.4f}", fmt::join(*e.vsd, " ")) : "");
    write_file_atomically(o.out / "errors.csv", per.str());
  }
  if (!o.init.empty()) {
    const auto initial = load_estimates(dataset, o.init, read_bop_results(o.init), o.objects, targets);
    const AccuracyReport r = report(errors_of(dataset, initial, config, o, ctx), config,
                                    targets ? &targets->instances : nullptr);
    print_table("Initial poses: " + o.init.string(), r);
    metrics["initial"] = to_json(r);
    append_csv(csv, "initial", r);
  }
  if (!o.steps_dir.empty()) metrics["steps"] = steps_report(dataset, o, config, targets);
  write_file_atomically(o.out / "metrics.csv", csv.str());
  write_file_atomically(o.out / "metrics.json", metrics.dump(2) + '\n');
  spdlog::info("wrote {}/metrics.json, metrics.csv{}{}", o.out.string(), o.results.empty() ? "" : ", errors.csv",
               o.steps_dir.empty() ? "" : ", accuracy_vs_steps.png");
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto o = std::make_shared<EvalOptions>();
  auto* cmd = app.add_subcommand(
      "eval",
      "Accuracy of pose estimates against a BOP dataset's ground truth: ADD(-S)@0.02/0.05/0.1d, "
      "Proj.2D@2/5/10px, rotation and translation errors, per-axis errors, BOP19's AR_VSD (where the "
      "test images have depth maps), AR_MSSD and AR_MSPD (with models_info's symmetries); per object and overall, "
      "beside the initial poses (--init) and per refinement step (--steps-dir). Writes "
      "OUT/metrics.json, metrics.csv, errors.csv and accuracy_vs_steps.png");
  cmd->add_option("--dataset", o->dataset, "BOP dataset folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o->split, "Split folder under the dataset")->capture_default_str();
  cmd->add_option("--results", o->results, "Estimates to evaluate (BOP results CSV)")->check(CLI::ExistingFile);
  cmd->add_option("--init", o->init, "Initial poses (BOP results CSV), evaluated beside them")->check(CLI::ExistingFile);
  cmd->add_option("--steps-dir", o->steps_dir,
                  "Folder of step_XXX.csv from posefree refine --trajectory-dir: accuracy at steps 0, 5, "
                  "10, 20, 50 and the last")->check(CLI::ExistingDirectory);
  cmd->add_option("--out", o->out, "Report folder")->capture_default_str();
  cmd->add_option("--objects", o->objects, "Object ids to evaluate (default: all)")->delimiter(',');
  cmd->add_option("--min-visib", o->min_visib, "Evaluate instances with visib_fract at least this")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--symmetric", o->symmetric, "Objects scored with ADD-S (default: LINEMOD's 3, 7, 10, 11)")
      ->delimiter(',')->capture_default_str();
  cmd->add_option("--vsd", o->vsd,
                  "BOP19's VSD (renders both poses on the GPU, compares them with the depth maps): auto (when "
                  "every image evaluated has SCENE/depth/IMAGE.png), on (an error without) or off")
      ->capture_default_str()->check(CLI::IsMember({"auto", "on", "off"}));
  cmd->add_option("--targets", o->targets,
                  "BOP's test targets: the BOP19 recalls are over their instances, one without an estimate counting "
                  "as missed (the leaderboard's way); auto: DATASET/test_targets_bop19.json with --split test, when "
                  "it exists; a file; or none (over the estimates)")->capture_default_str();
  cmd->add_option("--device", o->device, "Vulkan device index or name for VSD (default: POSEFREE_DEVICE, else best)");
  cmd->callback([o] {
    if (o->results.empty() && o->init.empty() && o->steps_dir.empty())
      throw std::invalid_argument("eval: give --results, --init or --steps-dir");
    run_eval(*o);
  });
}

}  // namespace posefree::cli
