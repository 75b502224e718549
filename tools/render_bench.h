// The measuring half of `posefree bench render` (tools/render_bench.cpp): workloads and jobs,
// the Rate timing, one row of each backend, and the breakdown of one batched submission.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/batch_renderer.h"
#include "engine/geometry.h"
#include "engine/gpu_mesh_table.h"
#include "engine/mesh.h"
#include "engine/vk/context.h"

namespace posefree::cli::render_bench {

using Clock = std::chrono::steady_clock;

// Every backend, in the order of the rows and the charts' legends.
inline const std::vector<std::string> kBackends{"silhouette", "vulkan", "pipeline", "layers", "cpu", "span",
                                                "conventional"};
// Those that score their hypotheses on the CPU, in fixed batches (--cpu-batch).
inline bool is_cpu_backend(const std::string& backend) { return backend == "cpu" || backend == "span"; }

// The hypotheses of one resolution: the object centred in a res x res crop (as a zoomed state
// crop is), its diameter spanning about 80% of it, under random rotations and a little jitter.
struct Workload {
  int width = 0, height = 0;
  std::vector<Hypothesis> hypotheses;  // cycled to fill any batch size
  Hypothesis target;                   // the pose whose mask every hypothesis is compared with
};

Workload make_workload(const Mesh& mesh, int res, uint32_t seed);
Workload workload_from_file(const std::filesystem::path& path);
std::vector<Hypothesis> take(const Workload& w, int count);

// What a row renders: hypotheses, each naming its mesh of the row's mesh table and its target,
// and the target poses, target i a pose of full mesh targets[i].mesh (every row's targets are
// rendered from the table of all full meshes).
struct Job {
  Workload poses;                    // the hypotheses (mesh and target set) and the raster size
  std::vector<Hypothesis> targets;
};

// One mesh (number `mesh` of the full meshes): its workload as it is, against its one target.
Job one_mesh_job(const Workload& w, int mesh);

// Every mesh: hypothesis i is one of mesh i % M's own, compared with that mesh's target.
Job mixed_job(std::span<const Workload> per_mesh);

// CPU time of the whole process so far, all threads (lavapipe's and the CPU reference's
// included), in seconds.
double process_cpu_seconds();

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

nlohmann::json to_json(const Row& r);

// Batched path: one submission renders `batch` hypotheses, reduces them against their targets on
// the GPU, and reads back only the statistics.
Row bench_batched(vulkan::Context& ctx, const GpuMeshTable& full_meshes, const GpuMeshTable& meshes,
                  const Job& job, int batch, Rasterizer rasterizer, double min_seconds);

// Fused silhouette path (engine/silhouette_stats.h): rasterisation and reduction in one pass,
// no visibility buffer; hypotheses that need clipping would go to the general path (none here
// are rendered that close).
Row bench_silhouette(vulkan::Context& ctx, const GpuMeshTable& full_meshes, const GpuMeshTable& meshes,
                     const Job& job, int batch, double min_seconds);

// Conventional path: full mesh through the fixed-function pipeline, one hypothesis per
// submission, whole mask read back, statistics computed on the CPU.
Row bench_conventional(vulkan::Context& ctx, const GpuMeshTable& mesh, const Job& job,
                       double min_seconds);

// The CPU backends, all cores: the reference rasteriser's masks and compute_mask_stats ("cpu"),
// or with `spans` the scalar floor ("span"): the reference's coverage as row spans in bit
// masks, statistics by popcount (cpu_silhouette_stats), the CPU twin of the fused pass.
Row bench_cpu(std::span<const Mesh> meshes, std::span<const Mesh> full_meshes, const Job& job,
              int batch, double min_seconds, bool spans);

// Where the time of one batched submission (compute rasteriser) goes, by subtraction of runs
// that do less: submission alone; clear + vertex work (every hypothesis far off-screen, so each
// triangle is transformed and rejected); render; render + reductions.
// A mixed table is dispatched over its largest mesh, so its triangle count is that mesh's.
void print_breakdown(vulkan::Context& ctx, const GpuMeshTable& mesh, const Job& job, int batch,
                     const std::string& label, nlohmann::json& out);

}  // namespace posefree::cli::render_bench
