// posefree bench render: hypotheses per second of the batched Vulkan path (render + GPU
// reductions, scalars read back) with either rasteriser, the CPU reference rasteriser, and the
// conventional path (full mesh through the fixed-function pipeline, one hypothesis per
// submission, whole mask read back, statistics on the CPU), over batch sizes, resolutions and
// full mesh vs LOD.
//
// Backends: vulkan (batched, compute rasteriser), pipeline (batched, fixed-function
// rasteriser, atlas of tiles), layers (the same with one framebuffer layer per hypothesis),
// cpu (CPU reference, all cores), conventional.
#include <chrono>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/batch_renderer.h"
#include "engine/cpu_raster.h"
#include "engine/lod_fidelity.h"
#include "engine/mask_readback.h"
#include "engine/mask_reducer.h"
#include "engine/target_masks.h"
#include "engine/views.h"
#include "tools/commands.h"
#include "tools/plot.h"
#include "shaders/gpu_layouts.h"
#include "tools/poses_file.h"

namespace posefree::cli {
namespace {

using Clock = std::chrono::steady_clock;

struct BenchRenderConfig {
  std::filesystem::path mesh;              // default: the shipped toy figure
  std::filesystem::path poses;             // optional POSES.json: exactly those hypotheses
  std::vector<int> batches{1, 4, 16, 64, 256, 1024};
  std::vector<int> resolutions{64, 128, 256};
  std::string lod = "auto";                // LOD rows: auto, a triangle count, or none (no LOD rows)
  std::vector<std::string> backends{"vulkan", "pipeline", "layers", "cpu", "conventional"};
  double min_seconds = 0.4;                // timing window per row
  int cpu_batch = 256;                     // hypotheses per CPU-reference row
  std::filesystem::path json_out = "bench_render.json";
  std::filesystem::path chart = "bench_render.png";
  std::string device;
  uint32_t seed = 1;
};

// The hypotheses of one resolution: the object centred in a res x res crop (as a zoomed state
// crop is), its diameter spanning about 80% of it, under random rotations and a little jitter.
struct Workload {
  int width = 0, height = 0;
  std::vector<Hypothesis> hypotheses;  // cycled to fill any batch size
  Hypothesis target;                   // the pose whose mask every hypothesis is compared with
};

Workload make_workload(const Mesh& mesh, int res, uint32_t seed) {
  Workload w{res, res, random_views(mesh, 1024, res, res, 0.8, seed), {}};
  for (Hypothesis& h : w.hypotheses) h.target = 0;
  w.target = w.hypotheses[0];
  w.target.target = -1;
  return w;
}

Workload workload_from_file(const std::filesystem::path& path) {
  const PosesFile f = read_poses_file(path);
  Workload w{f.width, f.height, {}, {}};
  for (const Pose& p : f.hypotheses) w.hypotheses.push_back({p, f.K, 0});
  w.target = {f.target.value_or(f.hypotheses[0]), f.K, -1};
  return w;
}

std::vector<Hypothesis> take(const Workload& w, int count) {
  std::vector<Hypothesis> out(count);
  for (int i = 0; i < count; ++i) out[i] = w.hypotheses[i % w.hypotheses.size()];
  return out;
}

// Repeats `step` (one submission of `per_step` hypotheses) for at least min_seconds after one
// warm-up, and returns hypotheses per second.
template <typename Step>
double rate_of(Step&& step, int per_step, double min_seconds) {
  step();
  int reps = 0;
  const auto start = Clock::now();
  double elapsed = 0;
  do {
    step();
    ++reps;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  } while (elapsed < min_seconds || reps < 2);
  return double(per_step) * reps / elapsed;
}

struct Row {
  std::string backend, mesh_kind;
  int batch = 0, width = 0, height = 0;
  size_t triangles = 0;
  double hypotheses_per_s = 0, fidelity_iou = 1.0;
  double device_memory_bytes = 0;
  uint64_t checksum = 0;  // sum of areas: keeps the work observable
};

nlohmann::json to_json(const Row& r) {
  return {{"backend", r.backend},     {"mesh", r.mesh_kind},
          {"batch", r.batch},         {"width", r.width},
          {"height", r.height},       {"triangles", r.triangles},
          {"hypotheses_per_s", r.hypotheses_per_s}, {"fidelity_iou", r.fidelity_iou},
          {"device_memory_bytes", r.device_memory_bytes}, {"area_checksum", r.checksum}};
}

// Batched path: one submission renders `batch` hypotheses, reduces them against the target on
// the GPU, and reads back only the statistics.
Row bench_batched(vulkan::Context& ctx, const GpuMesh& target_mesh, const GpuMesh& mesh,
                  const Workload& w, int batch, Rasterizer rasterizer, double min_seconds) {
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height, .max_batch = batch,
                               .rasterizer = rasterizer});
  TargetMasks targets(ctx, w.width, w.height, 1);
  MaskReducer reducer(ctx, renderer, &targets);
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, target_mesh, std::span(&w.target, 1));
    targets.record_store(cmd, renderer, 0);
  });
  const auto hyps = take(w, batch);
  Row row;
  row.hypotheses_per_s = rate_of(
      [&] {
        ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
          renderer.record(cmd, mesh, hyps);
          reducer.record(cmd);
        });
        row.checksum = 0;
        for (const MaskStats& s : reducer.results()) row.checksum += s.area;
      },
      batch, min_seconds);
  row.device_memory_bytes = double(renderer.memory_bytes() + mesh.memory_bytes() +
                                   sizeof(gpu::MaskStatsGpu) * batch + w.width * w.height);
  return row;
}

// Conventional path: full mesh through the fixed-function pipeline, one hypothesis per
// submission, whole mask read back, statistics computed on the CPU.
Row bench_conventional(vulkan::Context& ctx, const GpuMesh& mesh, const Workload& w,
                       double min_seconds) {
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height, .max_batch = 1,
                               .rasterizer = Rasterizer::kPipeline});
  MaskReadback readback(ctx, renderer);
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, std::span(&w.target, 1));
    readback.record(cmd);
  });
  const std::vector<uint8_t> target = readback.mask(0);
  Row row;
  size_t next = 0;
  row.hypotheses_per_s = rate_of(
      [&] {
        const Hypothesis& h = w.hypotheses[next++ % w.hypotheses.size()];
        ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
          renderer.record(cmd, mesh, std::span(&h, 1));
          readback.record(cmd);
        });
        row.checksum += compute_mask_stats(readback.mask(0), target, w.width, w.height).area;
      },
      1, min_seconds);
  row.device_memory_bytes = double(renderer.memory_bytes() + mesh.memory_bytes());
  return row;
}

// CPU reference rasteriser (all cores) plus CPU statistics.
Row bench_cpu(const Mesh& mesh, const Mesh& target_mesh, const Workload& w, int batch,
              double min_seconds) {
  const auto target = cpu_rasterize(target_mesh, std::span(&w.target, 1), w.width, w.height,
                                    {.depth = false});
  const auto hyps = take(w, batch);
  Row row;
  row.hypotheses_per_s = rate_of(
      [&] {
        const auto out = cpu_rasterize(mesh, hyps, w.width, w.height, {.depth = false});
        row.checksum = 0;
        for (int i = 0; i < batch; ++i)
          row.checksum += compute_mask_stats(out.mask_of(i), target.mask_of(0), w.width, w.height).area;
      },
      batch, min_seconds);
  return row;
}

// Where the time of one batched submission (compute rasteriser) goes, by subtraction of runs
// that do less: submission alone; clear + vertex work (every hypothesis far off-screen, so each
// triangle is transformed and rejected); render; render + reductions.
void print_breakdown(vulkan::Context& ctx, const GpuMesh& mesh, const Workload& w, int batch,
                     const std::string& label, nlohmann::json& out) {
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height, .max_batch = batch});
  TargetMasks targets(ctx, w.width, w.height, 1);
  MaskReducer reducer(ctx, renderer, &targets);
  auto hyps = take(w, batch);
  auto offscreen = hyps;
  for (auto& h : offscreen) h.pose.t.x += 1e4;  // projects far to the right of every tile
  auto ms_per = [&](auto&& step) { return 1000.0 / rate_of(step, 1, 0.5); };
  const double submit = ms_per([&] { ctx.submit_and_wait([](const vk::raii::CommandBuffer&) {}); });
  const double vertex = ms_per([&] {
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { renderer.record(cmd, mesh, offscreen); });
  });
  const double render = ms_per([&] {
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { renderer.record(cmd, mesh, hyps); });
  });
  const double total = ms_per([&] {
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, mesh, hyps);
      reducer.record(cmd);
    });
    (void)reducer.results();
  });
  const double vertex_only = std::max(0.0, vertex - submit);
  const double raster = std::max(0.0, render - vertex);
  const double reduce = std::max(0.0, total - render);
  fmt::print("\nTime per submission, {} ({} hypotheses at {}x{}, {} triangles): {:.2f} ms\n",
             label, batch, w.width, w.height, mesh.triangle_count(), total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "submission + sync", submit, 100 * submit / total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "clear + vertex transform + rejection", vertex_only,
             100 * vertex_only / total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "triangle setup + coverage + depth atomics", raster,
             100 * raster / total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "GPU reductions + read-back", reduce, 100 * reduce / total);
  out.push_back({{"label", label}, {"batch", batch}, {"width", w.width}, {"height", w.height},
                 {"triangles", mesh.triangle_count()}, {"total_ms", total}, {"submit_ms", submit},
                 {"vertex_ms", vertex_only}, {"raster_ms", raster}, {"reduce_ms", reduce}});
}

void print_table(const std::vector<Row>& rows) {
  fmt::print("\n{:<13} {:<5} {:>6} {:>9} {:>10} {:>14} {:>9} {:>11}\n", "backend", "mesh", "batch",
             "size", "triangles", "hypotheses/s", "fidelity", "memory MiB");
  for (const Row& r : rows)
    fmt::print("{:<13} {:<5} {:>6} {:>9} {:>10} {:>14.0f} {:>9.4f} {:>11.1f}\n", r.backend,
               r.mesh_kind, r.batch, fmt::format("{}x{}", r.width, r.height), r.triangles,
               r.hypotheses_per_s, r.fidelity_iou, r.device_memory_bytes / 1048576.0);
}

void write_charts(const BenchRenderConfig& cfg, const std::vector<Row>& rows,
                  const std::vector<int>& resolutions) {
  for (int res : resolutions) {
    plot::LineChart chart{fmt::format("Mask + IoU + centroid throughput at {}x{}", res, res),
                          "hypotheses per submission", "hypotheses / s", true, true, {}};
    auto series_for = [&](const std::string& backend, const std::string& kind) {
      plot::Series s{fmt::format("{} ({})", backend, kind), {}, {}};
      for (const Row& r : rows)
        if (r.width == res && r.backend == backend && r.mesh_kind == kind) {
          s.x.push_back(r.batch);
          s.y.push_back(r.hypotheses_per_s);
        }
      // Single-point backends are drawn flat across the batch axis for comparison.
      if (s.x.size() == 1) {
        const double y = s.y[0];
        s.x = {double(cfg.batches.front()), double(cfg.batches.back())};
        s.y = {y, y};
      }
      if (!s.x.empty()) chart.series.push_back(std::move(s));
    };
    for (const char* backend : {"vulkan", "pipeline", "layers", "cpu", "conventional"})
      for (const char* kind : {"lod", "full"}) series_for(backend, kind);
    if (chart.series.empty()) continue;
    auto path = cfg.chart;
    if (resolutions.size() > 1)
      path.replace_filename(fmt::format("{}_{}px{}", cfg.chart.stem().string(), res,
                                        cfg.chart.extension().string()));
    plot::write_chart(chart, path);
    spdlog::info("chart: {}", path.string());
  }
}

bool wants(const BenchRenderConfig& cfg, const std::string& backend) {
  return std::find(cfg.backends.begin(), cfg.backends.end(), backend) != cfg.backends.end();
}

void run_bench_render(BenchRenderConfig cfg) {
  if (cfg.mesh.empty()) cfg.mesh = default_mesh_path();
  for (const auto& b : cfg.backends)
    if (b != "vulkan" && b != "pipeline" && b != "layers" && b != "cpu" && b != "conventional")
      throw std::invalid_argument("--backends: unknown backend '" + b +
                                  "' (use vulkan, pipeline, layers, cpu, conventional)");
  vulkan::Context ctx({.device = cfg.device});
  const Mesh full = load_mesh(cfg.mesh);
  spdlog::info("mesh {}: {} vertices, {} triangles, diameter {:.1f} mm", cfg.mesh.string(),
               full.vertex_count(), full.triangle_count(), mesh_diameter(full));
  std::vector<Workload> workloads;
  if (!cfg.poses.empty()) {
    workloads.push_back(workload_from_file(cfg.poses));
    if (cfg.batches == BenchRenderConfig{}.batches)
      cfg.batches = {int(workloads[0].hypotheses.size())};
  } else {
    for (int res : cfg.resolutions) workloads.push_back(make_workload(full, res, cfg.seed));
  }
  GpuMesh gpu_full(ctx, full);
  std::vector<Row> rows;
  nlohmann::json breakdowns = nlohmann::json::array();
  std::vector<int> resolutions;
  for (const Workload& w : workloads) {
    resolutions.push_back(w.width);
    struct Variant {
      std::string kind;
      Mesh mesh;
      double fidelity;
    };
    std::vector<Variant> variants{{"full", full, 1.0}};
    if (cfg.lod != "none") {
      LodChoice lod = make_lod(ctx, full, cfg.lod, std::max(w.width, w.height));
      // Fidelity at exactly the benchmarked poses.
      const auto probe = take(w, std::min<int>(256, int(w.hypotheses.size())));
      const double f = measure_lod_fidelity(ctx, full, lod.mesh, probe, w.width, w.height).mean_iou;
      variants.push_back({"lod", std::move(lod.mesh), f});
    }
    for (const Variant& v : variants) {
      GpuMesh gpu_mesh(ctx, v.mesh);
      auto finish = [&](Row row, const std::string& backend, int batch) {
        row.backend = backend;
        row.mesh_kind = v.kind;
        row.batch = batch;
        row.width = w.width;
        row.height = w.height;
        row.triangles = v.mesh.triangle_count();
        row.fidelity_iou = v.fidelity;
        fmt::print("  {:<12} {:<4} {:>4}x{:<4} batch {:>5}: {:>10.0f} hypotheses/s\n", backend,
                   v.kind, w.width, w.height, batch, row.hypotheses_per_s);
        std::fflush(stdout);
        rows.push_back(row);
      };
      for (const auto& [backend, rasterizer] :
           {std::pair{"vulkan", Rasterizer::kCompute}, std::pair{"pipeline", Rasterizer::kPipeline},
            std::pair{"layers", Rasterizer::kPipelineLayers}}) {
        if (!wants(cfg, backend)) continue;
        for (int batch : cfg.batches) {
          try {
            finish(bench_batched(ctx, gpu_full, gpu_mesh, w, batch, rasterizer, cfg.min_seconds),
                   backend, batch);
          } catch (const vulkan::VulkanError& e) {  // e.g. 1024 at 256x256 exceeds a buffer limit
            fmt::print("  {:<12} {:<4} {:>4}x{:<4} batch {:>5}: skipped: {}\n", backend, v.kind,
                       w.width, w.height, batch, e.what());
          }
        }
      }
      if (wants(cfg, "cpu"))
        finish(bench_cpu(v.mesh, full, w, cfg.cpu_batch, cfg.min_seconds), "cpu", cfg.cpu_batch);
      if (wants(cfg, "conventional") && v.kind == "full")
        finish(bench_conventional(ctx, gpu_mesh, w, cfg.min_seconds), "conventional", 1);
    }
    // Breakdown at the headline setting: 256 per submission (or the largest batch asked for).
    if (wants(cfg, "vulkan")) {
      const int batch = std::find(cfg.batches.begin(), cfg.batches.end(), 256) != cfg.batches.end()
                            ? 256 : cfg.batches.back();
      for (const Variant& v : variants)
        print_breakdown(ctx, GpuMesh(ctx, v.mesh), w, batch, v.kind + " mesh", breakdowns);
    }
  }
  print_table(rows);
  // Speed-ups against the conventional path, measured in this run.
  for (int res : resolutions) {
    double conventional = 0, best_full = 0, best_lod = 0;
    for (const Row& r : rows) {
      if (r.width != res) continue;
      if (r.backend == "conventional") conventional = r.hypotheses_per_s;
      if (r.backend == "vulkan" && r.mesh_kind == "full") best_full = std::max(best_full, r.hypotheses_per_s);
      if (r.backend == "vulkan" && r.mesh_kind == "lod") best_lod = std::max(best_lod, r.hypotheses_per_s);
    }
    if (conventional > 0)
      fmt::print("{}x{}: best batched full mesh {:.1f}x, best batched LOD {:.1f}x the conventional path\n",
                 res, res, best_full / conventional, best_lod / conventional);
  }
  nlohmann::json j{{"device", ctx.info().name}, {"mesh", cfg.mesh.string()},
                   {"rows", nlohmann::json::array()}, {"breakdown", breakdowns}};
  for (const Row& r : rows) j["rows"].push_back(to_json(r));
  std::ofstream(cfg.json_out) << j.dump(1) << "\n";
  spdlog::info("results: {}", cfg.json_out.string());
  write_charts(cfg, rows, resolutions);
}

}  // namespace

void add_bench_render_command(CLI::App& bench) {
  auto cfg = std::make_shared<BenchRenderConfig>();
  auto* cmd = bench.add_subcommand(
      "render",
      "Hypotheses/s of the batched Vulkan path vs the CPU reference and the conventional "
      "one-pose-per-submission path; prints a table, writes JSON and charts");
  cmd->add_option("--mesh", cfg->mesh, "Mesh file (default: the shipped assets/toy_figure.ply)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--poses", cfg->poses, "POSES.json: benchmark exactly these hypotheses, camera and size")
      ->check(CLI::ExistingFile);
  cmd->add_option("--batch", cfg->batches, "Hypotheses per submission (list)")->capture_default_str();
  cmd->add_option("--res", cfg->resolutions, "Square resolutions (list)")->capture_default_str();
  cmd->add_option("--lod", cfg->lod, "LOD rows: auto, a triangle count, or none")->capture_default_str();
  cmd->add_option("--backends", cfg->backends, "Any of vulkan, pipeline, layers, cpu, conventional")
      ->capture_default_str();
  cmd->add_option("--min-time", cfg->min_seconds, "Seconds of timing per row")->capture_default_str();
  cmd->add_option("--cpu-batch", cfg->cpu_batch, "Hypotheses per CPU-reference row")->capture_default_str();
  cmd->add_option("--json", cfg->json_out, "JSON output")->capture_default_str();
  cmd->add_option("--chart", cfg->chart, "Chart image (one per resolution: _<res>px suffix)")
      ->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device index or name");
  cmd->add_option("--seed", cfg->seed, "Seed of the random poses")->capture_default_str();
  cmd->callback([cfg] { run_bench_render(*cfg); });
}

}  // namespace posefree::cli
