// Measures `posefree bench render`'s rows (tools/render_bench.h): builds the workloads and jobs,
// times each backend's submissions, and breaks one batched submission down by stage.
#include "tools/render_bench.h"

#include <algorithm>
#include <ctime>

#include <fmt/format.h>

#include "engine/cpu_raster.h"
#include "engine/mask_readback.h"
#include "engine/mask_reducer.h"
#include "engine/silhouette_stats.h"
#include "engine/target_masks.h"
#include "engine/views.h"
#include "shaders/gpu_layouts.h"
#include "tools/poses_file.h"

namespace posefree::cli::render_bench {
namespace {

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

}  // namespace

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

Job one_mesh_job(const Workload& w, int mesh) {
  Job job{w, {w.target}};
  for (Hypothesis& h : job.poses.hypotheses) {
    h.mesh = 0;
    h.target = 0;
  }
  job.targets[0].mesh = mesh;
  return job;
}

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

double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

nlohmann::json to_json(const Row& r) {
  return {{"backend", r.backend},     {"mesh", r.mesh_kind},     {"object", r.object},
          {"batch", r.batch},         {"width", r.width},
          {"height", r.height},       {"triangles", r.triangles},
          {"hypotheses_per_s", r.hypotheses_per_s}, {"cpu_us_per_hypothesis", r.cpu_us_per_hypothesis},
          {"fidelity_iou", r.fidelity_iou},
          {"device_memory_bytes", r.device_memory_bytes}, {"area_checksum", r.checksum}};
}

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

Row bench_cpu(std::span<const Mesh> meshes, std::span<const Mesh> full_meshes, const Job& job,
              int batch, double min_seconds, bool spans) {
  const Workload& w = job.poses;
  const auto targets = cpu_rasterize(full_meshes, job.targets, w.width, w.height, {.depth = false});
  const auto hyps = take(w, batch);
  Row row;
  row.set(rate_of(
      [&] {
        row.checksum = 0;
        if (spans) {
          for (const MaskStats& s : cpu_silhouette_stats(meshes, hyps, targets.mask, w.width, w.height))
            row.checksum += s.area;
          return;
        }
        const auto out = cpu_rasterize(meshes, hyps, w.width, w.height, {.depth = false});
        for (int i = 0; i < batch; ++i)
          row.checksum += compute_mask_stats(out.mask_of(i), targets.mask_of(hyps[i].target), w.width,
                                             w.height).area;
      },
      batch, min_seconds));
  return row;
}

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

}  // namespace posefree::cli::render_bench
