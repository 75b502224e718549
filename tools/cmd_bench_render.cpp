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
// cpu (CPU reference, all cores), conventional.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <filesystem>
#include <span>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "engine/batch_renderer.h"
#include "engine/cpu_raster.h"
#include "engine/lod_fidelity.h"
#include "engine/mask_readback.h"
#include "engine/mask_reducer.h"
#include "engine/silhouette_stats.h"
#include "engine/target_masks.h"
#include "engine/views.h"
#include "tools/commands.h"
#include "tools/plot.h"
#include "shaders/gpu_layouts.h"
#include "tools/poses_file.h"

namespace posefree::cli {
namespace {

using Clock = std::chrono::steady_clock;

// Every backend, in the order of the rows and the charts' legends.
const std::vector<std::string> kBackends{"silhouette", "vulkan", "pipeline", "layers", "cpu", "conventional"};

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

// What a row renders: hypotheses, each naming its mesh of the row's mesh table and its target,
// and the target poses, target i a pose of full mesh targets[i].mesh (every row's targets are
// rendered from the table of all full meshes).
struct Job {
  Workload poses;                    // the hypotheses (mesh and target set) and the raster size
  std::vector<Hypothesis> targets;
};

// One mesh (number `mesh` of the full meshes): its workload as it is, against its one target.
Job one_mesh_job(const Workload& w, int mesh) {
  Job job{w, {w.target}};
  for (Hypothesis& h : job.poses.hypotheses) {
    h.mesh = 0;
    h.target = 0;
  }
  job.targets[0].mesh = mesh;
  return job;
}

// Every mesh: hypothesis i is one of mesh i % M's own, compared with that mesh's target.
Job mixed_job(std::span<const Workload> per_mesh) {
  Job job{{per_mesh[0].width, per_mesh[0].height, {}, {}}, {}};
  const int meshes = int(per_mesh.size());
  for (size_t k = 0; k < per_mesh[0].hypotheses.size(); ++k)
    for (int m = 0; m < meshes; ++m) {
      Hypothesis h = per_mesh[m].hypotheses[k % per_mesh[m].hypotheses.size()];
      h.mesh = m;
      h.target = m;
      job.poses.hypotheses.push_back(h);
    }
  for (int m = 0; m < meshes; ++m) {
    job.targets.push_back(per_mesh[m].target);
    job.targets.back().mesh = m;
  }
  return job;
}

// CPU time of the whole process so far, all threads (lavapipe's and the CPU reference's
// included), in seconds.
double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// What a row measured: hypotheses per wall-clock second, and CPU time per hypothesis. On a
// shared machine the second is steadier: another tenant's load stretches the wall clock but not
// the cycles this process itself spends (lavapipe runs the "device" on the same cores).
struct Rate {
  double per_s = 0;
  double cpu_us = 0;  // per hypothesis
};

// Repeats `step` (one submission of `per_step` hypotheses) for at least min_seconds after one
// warm-up.
template <typename Step>
Rate rate_of(Step&& step, int per_step, double min_seconds) {
  step();
  int reps = 0;
  const auto start = Clock::now();
  const double cpu_start = process_cpu_seconds();
  double elapsed = 0;
  do {
    step();
    ++reps;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  } while (elapsed < min_seconds || reps < 2);
  const double hypotheses = double(per_step) * reps;
  return {hypotheses / elapsed, 1e6 * (process_cpu_seconds() - cpu_start) / hypotheses};
}

struct Row {
  std::string backend, mesh_kind;
  std::string object;  // the mesh's name, or "mixed"
  int batch = 0, width = 0, height = 0;
  size_t triangles = 0;
  double hypotheses_per_s = 0, fidelity_iou = 1.0;
  double cpu_us_per_hypothesis = 0;  // process CPU time, all threads (Rate)
  double device_memory_bytes = 0;
  uint64_t checksum = 0;  // sum of areas: keeps the work observable

  void set(const Rate& r) {
    hypotheses_per_s = r.per_s;
    cpu_us_per_hypothesis = r.cpu_us;
  }
};

nlohmann::json to_json(const Row& r) {
  return {{"backend", r.backend},     {"mesh", r.mesh_kind},     {"object", r.object},
          {"batch", r.batch},         {"width", r.width},
          {"height", r.height},       {"triangles", r.triangles},
          {"hypotheses_per_s", r.hypotheses_per_s}, {"cpu_us_per_hypothesis", r.cpu_us_per_hypothesis},
          {"fidelity_iou", r.fidelity_iou},
          {"device_memory_bytes", r.device_memory_bytes}, {"area_checksum", r.checksum}};
}

// The job's target masks, rendered from the full meshes `batch` at a time.
void store_targets(vulkan::Context& ctx, BatchRenderer& renderer, const GpuMeshTable& full_meshes,
                   const Job& job, TargetMasks& targets) {
  const std::span<const Hypothesis> poses(job.targets);
  for (size_t first = 0; first < poses.size(); first += size_t(renderer.options().max_batch)) {
    const auto chunk = poses.subspan(first, std::min(poses.size() - first, size_t(renderer.options().max_batch)));
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, full_meshes, chunk);
      targets.record_store(cmd, renderer, int(first));
    });
  }
}

// Batched path: one submission renders `batch` hypotheses, reduces them against their targets on
// the GPU, and reads back only the statistics.
Row bench_batched(vulkan::Context& ctx, const GpuMeshTable& full_meshes, const GpuMeshTable& meshes,
                  const Job& job, int batch, Rasterizer rasterizer, double min_seconds) {
  const Workload& w = job.poses;
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height, .max_batch = batch,
                               .rasterizer = rasterizer});
  TargetMasks targets(ctx, w.width, w.height, int(job.targets.size()));
  MaskReducer reducer(ctx, renderer, &targets);
  store_targets(ctx, renderer, full_meshes, job, targets);
  const auto hyps = take(w, batch);
  Row row;
  row.set(rate_of(
      [&] {
        ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
          renderer.record(cmd, meshes, hyps);
          reducer.record(cmd);
        });
        row.checksum = 0;
        for (const MaskStats& s : reducer.results()) row.checksum += s.area;
      },
      batch, min_seconds));
  row.device_memory_bytes = double(renderer.memory_bytes() + meshes.memory_bytes() +
                                   sizeof(gpu::MaskStatsGpu) * batch +
                                   double(w.width) * w.height * job.targets.size());
  return row;
}

// Fused silhouette path (engine/silhouette_stats.h): rasterisation and reduction in one pass,
// no visibility buffer; hypotheses that need clipping would go to the general path (none here
// are rendered that close).
Row bench_silhouette(vulkan::Context& ctx, const GpuMeshTable& full_meshes, const GpuMeshTable& meshes,
                     const Job& job, int batch, double min_seconds) {
  const Workload& w = job.poses;
  // Only the targets need a visibility buffer: rendered in as many batches as it holds, so this
  // path runs batches the general one cannot (1024 at 256x256 on lavapipe).
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height,
                               .max_batch = std::min(batch, BatchRenderer::max_batch_for(ctx, w.width, w.height))});
  TargetMasks targets(ctx, w.width, w.height, int(job.targets.size()));
  store_targets(ctx, renderer, full_meshes, job, targets);
  SilhouetteStats silhouettes(ctx, targets, batch);
  const auto hyps = take(w, batch);
  Row row;
  row.set(rate_of(
      [&] {
        ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { silhouettes.record(cmd, meshes, hyps); });
        row.checksum = 0;
        for (const auto& s : silhouettes.results())
          if (s) row.checksum += s->area;
      },
      batch, min_seconds));
  row.device_memory_bytes = double(meshes.memory_bytes() + silhouettes.memory_bytes() +
                                   targets.buffer().size() + targets.bits().size());
  return row;
}

// Conventional path: full mesh through the fixed-function pipeline, one hypothesis per
// submission, whole mask read back, statistics computed on the CPU.
Row bench_conventional(vulkan::Context& ctx, const GpuMeshTable& mesh, const Job& job,
                       double min_seconds) {
  const Workload& w = job.poses;
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height, .max_batch = 1,
                               .rasterizer = Rasterizer::kPipeline});
  MaskReadback readback(ctx, renderer);
  Hypothesis target_pose = job.targets[0];
  target_pose.mesh = 0;  // the full mesh is this row's one-mesh table
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, mesh, std::span(&target_pose, 1));
    readback.record(cmd);
  });
  const std::vector<uint8_t> target = readback.mask(0);
  Row row;
  size_t next = 0;
  row.set(rate_of(
      [&] {
        const Hypothesis& h = w.hypotheses[next++ % w.hypotheses.size()];
        ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
          renderer.record(cmd, mesh, std::span(&h, 1));
          readback.record(cmd);
        });
        row.checksum += compute_mask_stats(readback.mask(0), target, w.width, w.height).area;
      },
      1, min_seconds));
  row.device_memory_bytes = double(renderer.memory_bytes() + mesh.memory_bytes());
  return row;
}

// CPU reference rasteriser (all cores) plus CPU statistics.
Row bench_cpu(std::span<const Mesh> meshes, std::span<const Mesh> full_meshes, const Job& job,
              int batch, double min_seconds) {
  const Workload& w = job.poses;
  const auto targets = cpu_rasterize(full_meshes, job.targets, w.width, w.height, {.depth = false});
  const auto hyps = take(w, batch);
  Row row;
  row.set(rate_of(
      [&] {
        const auto out = cpu_rasterize(meshes, hyps, w.width, w.height, {.depth = false});
        row.checksum = 0;
        for (int i = 0; i < batch; ++i)
          row.checksum += compute_mask_stats(out.mask_of(i), targets.mask_of(hyps[i].target), w.width,
                                             w.height).area;
      },
      batch, min_seconds));
  return row;
}

// Where the time of one batched submission (compute rasteriser) goes, by subtraction of runs
// that do less: submission alone; clear + vertex work (every hypothesis far off-screen, so each
// triangle is transformed and rejected); render; render + reductions.
// A mixed table is dispatched over its largest mesh, so its triangle count is that mesh's.
void print_breakdown(vulkan::Context& ctx, const GpuMeshTable& mesh, const Job& job, int batch,
                     const std::string& label, nlohmann::json& out) {
  const Workload& w = job.poses;
  BatchRenderer renderer(ctx, {.width = w.width, .height = w.height, .max_batch = batch});
  TargetMasks targets(ctx, w.width, w.height, int(job.targets.size()));
  MaskReducer reducer(ctx, renderer, &targets);
  auto hyps = take(w, batch);
  auto offscreen = hyps;
  for (auto& h : offscreen) h.pose.t.x += 1e4;  // projects far to the right of every tile
  auto ms_per = [&](auto&& step) { return 1000.0 / rate_of(step, 1, 0.5).per_s; };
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
  fmt::print("\nTime per submission, {} ({} hypotheses at {}x{}, {} triangles{}): {:.2f} ms\n",
             label, batch, w.width, w.height, mesh.max_triangle_count(),
             mesh.size() > 1 ? " in the largest mesh" : "", total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "submission + sync", submit, 100 * submit / total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "clear + vertex transform + rejection", vertex_only,
             100 * vertex_only / total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "triangle setup + coverage + depth atomics", raster,
             100 * raster / total);
  fmt::print("  {:<40} {:>8.2f} ms {:>5.1f}%\n", "GPU reductions + read-back", reduce, 100 * reduce / total);
  out.push_back({{"label", label}, {"batch", batch}, {"width", w.width}, {"height", w.height},
                 {"triangles", mesh.max_triangle_count()}, {"total_ms", total}, {"submit_ms", submit},
                 {"vertex_ms", vertex_only}, {"raster_ms", raster}, {"reduce_ms", reduce}});
}

void print_table(const std::vector<Row>& rows) {
  fmt::print("\n{:<13} {:<12} {:<5} {:>6} {:>9} {:>10} {:>14} {:>11} {:>9} {:>11}\n", "backend", "object",
             "mesh", "batch", "size", "triangles", "hypotheses/s", "CPU us/hyp", "fidelity", "memory MiB");
  for (const Row& r : rows)
    fmt::print("{:<13} {:<12} {:<5} {:>6} {:>9} {:>10} {:>14.0f} {:>11.1f} {:>9.4f} {:>11.1f}\n", r.backend,
               r.object, r.mesh_kind, r.batch, fmt::format("{}x{}", r.width, r.height), r.triangles,
               r.hypotheses_per_s, r.cpu_us_per_hypothesis, r.fidelity_iou, r.device_memory_bytes / 1048576.0);
}

// A mixed row against the same hypotheses rendered as one-mesh batches of the same size: those
// take the mean of 1 / rate over the meshes per hypothesis (round-robin: equal shares), so
// their rate is the harmonic mean of the one-mesh rows, and their CPU time per hypothesis the
// mean of the rows' (steadier than the rate on a shared machine).
void print_mixed_summary(const std::vector<Row>& rows) {
  bool header = false;
  for (const Row& mixed : rows) {
    if (mixed.object != "mixed") continue;
    double inverse_sum = 0, cpu_us_sum = 0;
    std::string parts;
    int meshes = 0;
    for (const Row& r : rows)
      if (r.object != "mixed" && r.backend == mixed.backend && r.mesh_kind == mixed.mesh_kind &&
          r.batch == mixed.batch && r.width == mixed.width && r.height == mixed.height &&
          r.hypotheses_per_s > 0) {
        inverse_sum += 1.0 / r.hypotheses_per_s;
        cpu_us_sum += r.cpu_us_per_hypothesis;
        parts += fmt::format("{}{} {:.0f}", meshes++ ? ", " : "", r.object, r.hypotheses_per_s);
      }
    if (meshes == 0) continue;
    if (!header)
      fmt::print("\nMixed batches (round-robin over the meshes, one submission) vs the same "
                 "hypotheses as one-mesh batches:\n");
    header = true;
    const double separate = meshes / inverse_sum, separate_cpu_us = cpu_us_sum / meshes;
    fmt::print("  {:<12} {:<4} {:>4}x{:<4} batch {:>5}: mixed {:>7.0f}/s, one-mesh {:>7.0f}/s "
               "(harmonic mean of {}): {:.2f}x; CPU us/hyp mixed {:.0f}, one-mesh {:.0f}\n",
               mixed.backend, mixed.mesh_kind, mixed.width, mixed.height, mixed.batch,
               mixed.hypotheses_per_s, separate, parts, mixed.hypotheses_per_s / separate,
               mixed.cpu_us_per_hypothesis, separate_cpu_us);
  }
}

// Hypotheses/s against triangles per hypothesis, one chart per resolution: a point per one-mesh
// row set (every --mesh, full and LOD), a line per backend, at the batch nearest 256 (the CPU
// reference at its own batch, the conventional path at 1). Several meshes give several points.
void write_triangle_charts(const BenchRenderConfig& cfg, const std::vector<Row>& rows,
                           const std::vector<int>& resolutions) {
  int batch = cfg.batches.front();
  for (const int b : cfg.batches)
    if (std::abs(b - 256) < std::abs(batch - 256)) batch = b;
  for (int res : resolutions) {
    plot::LineChart chart{
        fmt::format("Throughput against mesh size at {}x{}, {} per submission", res, res, batch),
        "triangles per hypothesis", "hypotheses / s", true, true, {}};
    for (const std::string& backend : kBackends) {
      std::vector<std::pair<double, double>> points;
      for (const Row& r : rows) {
        const bool batched = r.backend != "cpu" && r.backend != "conventional";
        if (r.width == res && r.backend == backend && r.object != "mixed" && r.hypotheses_per_s > 0 &&
            (!batched || r.batch == batch))
          points.emplace_back(double(r.triangles), r.hypotheses_per_s);
      }
      if (points.size() < 2) continue;  // a line needs two meshes (a full mesh and its LOD)
      std::sort(points.begin(), points.end());
      plot::Series s{backend, {}, {}};
      for (const auto& [x, y] : points) s.x.push_back(x), s.y.push_back(y);
      chart.series.push_back(std::move(s));
    }
    if (chart.series.empty()) continue;
    const auto path = cfg.out / fmt::format("bench_render_triangles_{}px.png", res);
    plot::write_chart(chart, path);
    spdlog::info("chart: {}", path.string());
  }
}

// Hypotheses/s against the batch size, one chart per resolution.
void write_batch_charts(const BenchRenderConfig& cfg, const std::vector<Row>& rows,
                        const std::vector<int>& resolutions) {
  for (int res : resolutions) {
    plot::LineChart chart{fmt::format("Mask + IoU + centroid throughput at {}x{}", res, res),
                          "hypotheses per submission", "hypotheses / s", true, true, {}};
    // The first mesh and the mix: a line per backend and mesh of every mesh would be more lines
    // than a chart can tell apart (write_triangle_charts has a point for each mesh).
    std::vector<std::string> objects;
    for (const Row& r : rows)
      if (std::find(objects.begin(), objects.end(), r.object) == objects.end() &&
          (objects.empty() || r.object == "mixed"))
        objects.push_back(r.object);
    auto series_for = [&](const std::string& backend, const std::string& kind, const std::string& object) {
      plot::Series s{objects.size() > 1 ? fmt::format("{} ({}, {})", backend, kind, object)
                                        : fmt::format("{} ({})", backend, kind),
                     {}, {}};
      for (const Row& r : rows)
        if (r.width == res && r.backend == backend && r.mesh_kind == kind && r.object == object) {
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
    for (const std::string& backend : kBackends)
      for (const char* kind : {"lod", "full"})
        for (const std::string& object : objects) series_for(backend, kind, object);
    if (chart.series.empty()) continue;
    const auto path = cfg.out / fmt::format("bench_render_{}px.png", res);
    plot::write_chart(chart, path);
    spdlog::info("chart: {}", path.string());
  }
}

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
    finish(bench_cpu(set.meshes, fulls, set.job, cfg.cpu_batch, cfg.min_seconds), "cpu", cfg.cpu_batch);
  if (wants(cfg, "conventional") && set.kind == "full" && set.meshes.size() == 1)
    finish(bench_conventional(ctx, table, set.job, cfg.min_seconds), "conventional", 1);
}

void run_bench_render(BenchRenderConfig cfg) {
  if (cfg.meshes.empty()) cfg.meshes = {default_mesh_path()};
  for (const auto& b : cfg.backends)
    if (b != "silhouette" && b != "vulkan" && b != "pipeline" && b != "layers" && b != "cpu" &&
        b != "conventional")
      throw std::invalid_argument("--backends: unknown backend '" + b +
                                  "' (use silhouette, vulkan, pipeline, layers, cpu, conventional)");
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
  write_batch_charts(cfg, rows, resolutions);
  write_triangle_charts(cfg, rows, resolutions);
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
  cmd->add_option("--backends", cfg->backends, "Any of silhouette, vulkan, pipeline, layers, cpu, conventional")
      ->capture_default_str();
  cmd->add_option("--min-time", cfg->min_seconds, "Seconds of timing per row")->capture_default_str();
  cmd->add_option("--cpu-batch", cfg->cpu_batch, "Hypotheses per CPU-reference row")->capture_default_str();
  cmd->add_option("--out", cfg->out,
                  "Folder of the results: bench_render.json and two charts per resolution, against the batch size "
                  "(bench_render_<res>px.png) and against triangles (bench_render_triangles_<res>px.png)")
      ->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device index or name");
  cmd->add_option("--seed", cfg->seed, "Seed of the random poses")->capture_default_str();
  cmd->callback([cfg] { run_bench_render(*cfg); });
}

}  // namespace posefree::cli
