// posefree bench render: hypotheses per second of the batched Vulkan path (render + GPU
// reductions, scalars read back) with either rasteriser, the CPU reference rasteriser, and the
// conventional path (full mesh through the fixed-function pipeline, one hypothesis per
// submission, whole mask read back, statistics on the CPU), over batch sizes, resolutions and
// full mesh vs LOD. With several meshes, every mesh gets its rows and a mixed batch (hypotheses
// assigned round-robin over the meshes, one mesh table, one submission) gets rows beside them,
// compared with the same hypotheses rendered as one-mesh batches.
//
// Backends: silhouette (batched, fused silhouette rasterisation and reduction: the scoring path),
// vulkan (batched, compute rasteriser into the visibility buffer), pipeline (batched, fixed-function
// rasteriser, atlas of tiles), layers (the same with one framebuffer layer per hypothesis),
// cpu (CPU reference, all cores), span (the scalar floor: the reference's coverage as row spans
// into bit masks and popcount statistics, all cores), conventional.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <span>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "engine/batch_renderer.h"
#include "engine/lod_fidelity.h"
#include "engine/silhouette_stats.h"
#include "tools/commands.h"
#include "tools/render_bench.h"
#include "tools/render_bench_report.h"

namespace posefree::cli {
namespace {

using namespace render_bench;

struct BenchRenderConfig {
  std::vector<std::filesystem::path> meshes;  // default: the shipped toy figure
  std::filesystem::path poses;             // optional POSES.json: exactly those hypotheses
  std::vector<int> batches{1, 4, 16, 64, 256, 1024};
  std::vector<int> resolutions{64, 128, 256};
  std::string lod = "auto";                // LOD rows: auto, a triangle count, or none (no LOD rows)
  std::vector<std::string> backends = kBackends;
  double min_seconds = 0.4;                // timing window per row
  int cpu_batch = 256;                     // hypotheses per CPU-reference row
  std::filesystem::path out = "out/bench_render";  // bench_render.json and bench_render_<res>px.png
  std::string device;
  uint32_t seed = 1;
};

bool wants(const BenchRenderConfig& cfg, const std::string& backend) {
  return std::find(cfg.backends.begin(), cfg.backends.end(), backend) != cfg.backends.end();
}

// The meshes one set of rows draws: one mesh (its full mesh or LOD) or the mix of all of them.
struct RowSet {
  std::string object, kind;            // mesh name or "mixed"; "full" or "lod"
  std::vector<Mesh> meshes;            // the row's mesh table
  Job job;
  double fidelity = 1.0;               // silhouette fidelity at the benchmarked poses (mean)
};

// The full mesh and (unless --lod none) its LOD, with the LOD's fidelity at the benchmarked poses.
std::vector<std::pair<Mesh, double>> variants_of(vulkan::Context& ctx, const Mesh& full,
                                                 const BenchRenderConfig& cfg, const Workload& w) {
  std::vector<std::pair<Mesh, double>> variants{{full, 1.0}};
  if (cfg.lod != "none") {
    LodChoice lod = make_lod(ctx, full, cfg.lod, std::max(w.width, w.height));
    const auto probe = take(w, std::min<int>(256, int(w.hypotheses.size())));
    const double f = measure_lod_fidelity(ctx, full, lod.mesh, probe, w.width, w.height).mean_iou;
    variants.emplace_back(std::move(lod.mesh), f);
  }
  return variants;
}

// Every backend's rows of one set: batched rows per batch size, the CPU reference, and (one full
// mesh only) the conventional path.
void bench_rows(vulkan::Context& ctx, const BenchRenderConfig& cfg, const GpuMeshTable& full_table,
                std::span<const Mesh> fulls, const RowSet& set, std::vector<Row>& rows) {
  const GpuMeshTable table(ctx, set.meshes);
  const Workload& w = set.job.poses;
  double triangles = 0;  // per hypothesis, over the round-robin mix
  for (const Mesh& m : set.meshes) triangles += double(m.triangle_count()) / double(set.meshes.size());
  auto finish = [&](Row row, const std::string& backend, int batch) {
    row.backend = backend;
    row.mesh_kind = set.kind;
    row.object = set.object;
    row.batch = batch;
    row.width = w.width;
    row.height = w.height;
    row.triangles = size_t(std::lround(triangles));
    row.fidelity_iou = set.fidelity;
    fmt::print("  {:<12} {:<12} {:<4} {:>4}x{:<4} batch {:>5}: {:>10.0f} hypotheses/s\n", backend,
               set.object, set.kind, w.width, w.height, batch, row.hypotheses_per_s);
    std::fflush(stdout);
    rows.push_back(row);
  };
  for (const auto& [backend, rasterizer] :
       {std::pair{"vulkan", Rasterizer::kCompute}, std::pair{"pipeline", Rasterizer::kPipeline},
        std::pair{"layers", Rasterizer::kPipelineLayers}}) {
    if (!wants(cfg, backend)) continue;
    for (int batch : cfg.batches) {
      try {
        finish(bench_batched(ctx, full_table, table, set.job, batch, rasterizer, cfg.min_seconds),
               backend, batch);
      } catch (const vulkan::VulkanError& e) {  // e.g. 1024 at 256x256 exceeds a buffer limit
        fmt::print("  {:<12} {:<12} {:<4} {:>4}x{:<4} batch {:>5}: skipped: {}\n", backend,
                   set.object, set.kind, w.width, w.height, batch, e.what());
      }
    }
  }
  if (wants(cfg, "silhouette"))
    for (int batch : cfg.batches) {
      if (!SilhouetteStats::supports(ctx, w.width, w.height)) {
        fmt::print("  {:<12} {:<12} {:<4} {:>4}x{:<4}: skipped: larger than the fused pass's bit mask, "
                   "or the device lacks its shared memory\n",
                   "silhouette", set.object, set.kind, w.width, w.height);
        break;
      }
      finish(bench_silhouette(ctx, full_table, table, set.job, batch, cfg.min_seconds), "silhouette", batch);
    }
  if (wants(cfg, "cpu"))
    finish(bench_cpu(set.meshes, fulls, set.job, cfg.cpu_batch, cfg.min_seconds, false), "cpu", cfg.cpu_batch);
  if (wants(cfg, "span"))
    finish(bench_cpu(set.meshes, fulls, set.job, cfg.cpu_batch, cfg.min_seconds, true), "span", cfg.cpu_batch);
  if (wants(cfg, "conventional") && set.kind == "full" && set.meshes.size() == 1)
    finish(bench_conventional(ctx, table, set.job, cfg.min_seconds), "conventional", 1);
}

void run_bench_render(BenchRenderConfig cfg) {
  if (cfg.meshes.empty()) cfg.meshes = {default_mesh_path()};
  for (const auto& b : cfg.backends)
    if (std::find(kBackends.begin(), kBackends.end(), b) == kBackends.end())
      throw std::invalid_argument(fmt::format("--backends: unknown backend '{}' (use {})", b, fmt::join(kBackends, ", ")));
  vulkan::Context ctx({.device = cfg.device});
  std::vector<Mesh> fulls;
  for (const auto& path : cfg.meshes) {
    fulls.push_back(load_mesh(path));
    spdlog::info("mesh {}: {} vertices, {} triangles, diameter {:.1f} mm", path.string(),
                 fulls.back().vertex_count(), fulls.back().triangle_count(), mesh_diameter(fulls.back()));
  }
  const int mesh_count = int(fulls.size());
  // Per resolution, one workload per mesh (or the poses file's, the same for every mesh).
  std::vector<std::vector<Workload>> workloads;
  if (!cfg.poses.empty()) {
    workloads.emplace_back(size_t(mesh_count), workload_from_file(cfg.poses));
    if (cfg.batches == BenchRenderConfig{}.batches)
      cfg.batches = {int(workloads[0][0].hypotheses.size())};
  } else {
    for (int res : cfg.resolutions) {
      workloads.emplace_back();
      for (const Mesh& full : fulls) workloads.back().push_back(make_workload(full, res, cfg.seed));
    }
  }
  const GpuMeshTable full_table(ctx, fulls);  // every row's targets are drawn from it
  std::vector<Row> rows;
  nlohmann::json breakdowns = nlohmann::json::array();
  std::vector<int> resolutions;
  for (const std::vector<Workload>& per_mesh : workloads) {
    resolutions.push_back(per_mesh[0].width);
    std::vector<std::vector<std::pair<Mesh, double>>> variants;  // [mesh][full, lod]
    for (int m = 0; m < mesh_count; ++m) variants.push_back(variants_of(ctx, fulls[m], cfg, per_mesh[m]));
    std::vector<RowSet> sets;
    for (int m = 0; m < mesh_count; ++m)
      for (size_t k = 0; k < variants[m].size(); ++k)
        sets.push_back({fulls[m].name, k ? "lod" : "full", {variants[m][k].first},
                        one_mesh_job(per_mesh[m], m), variants[m][k].second});
    if (mesh_count > 1)
      for (size_t k = 0; k < variants[0].size(); ++k) {
        RowSet mixed{"mixed", k ? "lod" : "full", {}, mixed_job(per_mesh), 0.0};
        for (int m = 0; m < mesh_count; ++m) {
          mixed.meshes.push_back(variants[m][k].first);
          mixed.fidelity += variants[m][k].second / mesh_count;
        }
        sets.push_back(std::move(mixed));
      }
    for (const RowSet& set : sets) bench_rows(ctx, cfg, full_table, fulls, set, rows);
    // Breakdown at the headline setting: 256 per submission (or the largest batch asked for that
    // the visibility buffer holds at this size), for the first mesh and the mix.
    if (wants(cfg, "vulkan")) {
      const int fit = BatchRenderer::max_batch_for(ctx, per_mesh[0].width, per_mesh[0].height);
      int batch = 0;
      for (const int b : cfg.batches)
        if (b <= fit) batch = std::max(batch, b);
      if (std::find(cfg.batches.begin(), cfg.batches.end(), 256) != cfg.batches.end() && 256 <= fit) batch = 256;
      for (const RowSet& set : sets)
        if (batch > 0 && (set.object == fulls[0].name || set.object == "mixed"))
          print_breakdown(ctx, GpuMeshTable(ctx, set.meshes), set.job, batch,
                          (set.object == "mixed" ? "mixed " : "") + set.kind + " mesh", breakdowns);
    }
  }
  print_table(rows);
  print_mixed_summary(rows);
  // Speed-ups against the conventional path, measured in this run, per mesh.
  for (int res : resolutions)
    for (const Mesh& full : fulls) {
      double conventional = 0, best_full = 0, best_lod = 0;
      for (const Row& r : rows) {
        if (r.width != res || r.object != full.name) continue;
        if (r.backend == "conventional") conventional = r.hypotheses_per_s;
        const bool batched = r.backend == "vulkan" || r.backend == "silhouette";
        if (batched && r.mesh_kind == "full") best_full = std::max(best_full, r.hypotheses_per_s);
        if (batched && r.mesh_kind == "lod") best_lod = std::max(best_lod, r.hypotheses_per_s);
      }
      if (conventional > 0)
        fmt::print("{}x{}{}: best batched full mesh {:.1f}x, best batched LOD {:.1f}x the conventional path\n",
                   res, res, mesh_count > 1 ? ", " + full.name : "", best_full / conventional,
                   best_lod / conventional);
    }
  nlohmann::json j{{"device", ctx.info().name}, {"mesh", cfg.meshes[0].string()},
                   {"meshes", nlohmann::json::array()}, {"rows", nlohmann::json::array()},
                   {"breakdown", breakdowns}};
  for (const auto& path : cfg.meshes) j["meshes"].push_back(path.string());
  for (const Row& r : rows) j["rows"].push_back(to_json(r));
  std::filesystem::create_directories(cfg.out);
  const auto json_path = cfg.out / "bench_render.json";
  write_file_atomically(json_path, j.dump(1) + "\n");
  spdlog::info("results: {}", json_path.string());
  write_batch_charts(cfg.out, cfg.batches, rows, resolutions);
  write_triangle_charts(cfg.out, cfg.batches, rows, resolutions);
}

}  // namespace

void add_bench_render_command(CLI::App& bench) {
  auto cfg = std::make_shared<BenchRenderConfig>();
  auto* cmd = bench.add_subcommand(
      "render",
      "Hypotheses/s of the batched Vulkan path vs the CPU reference and the conventional "
      "one-pose-per-submission path; prints a table, writes JSON and charts");
  cmd->add_option("--mesh", cfg->meshes,
                  "Mesh file(s) (default: the shipped assets/toy_figure.ply); with several (--mesh A B "
                  "C, or repeated), each gets its rows and a mixed batch, round-robin over them, gets "
                  "its own")
      ->check(CLI::ExistingFile);
  cmd->add_option("--poses", cfg->poses, "POSES.json: benchmark exactly these hypotheses, camera and size")
      ->check(CLI::ExistingFile);
  cmd->add_option("--batch", cfg->batches, "Hypotheses per submission (list)")->capture_default_str();
  cmd->add_option("--res", cfg->resolutions, "Square resolutions (list)")->capture_default_str();
  cmd->add_option("--lod", cfg->lod, "LOD rows: auto, a triangle count, or none")->capture_default_str();
  cmd->add_option("--backends", cfg->backends, "Any of silhouette, vulkan, pipeline, layers, cpu, span, conventional")
      ->capture_default_str();
  cmd->add_option("--min-time", cfg->min_seconds, "Seconds of timing per row")->capture_default_str();
  cmd->add_option("--cpu-batch", cfg->cpu_batch, "Hypotheses per row of the CPU backends (cpu, span)")->capture_default_str();
  cmd->add_option("--out", cfg->out,
                  "Folder of the results: bench_render.json and two charts per resolution, against the batch size "
                  "(bench_render_<res>px.png) and against triangles (bench_render_triangles_<res>px.png)")
      ->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device index or name");
  cmd->add_option("--seed", cfg->seed, "Seed of the random poses")->capture_default_str();
  cmd->callback([cfg] { run_bench_render(*cfg); });
}

}  // namespace posefree::cli
