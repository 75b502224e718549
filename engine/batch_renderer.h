// Renders up to `max_batch` pose hypotheses in one submission into a visibility buffer: [N][H][W]
// 64-bit words holding the nearest surface's reversed depth (near / Z) and triangle
// (shaders/gpu_layouts.h). Masks, depth maps, colour images and the reductions are all derived
// from it by later passes in the same submission; nothing is read back here. Each hypothesis
// draws its own mesh of a mesh table (Hypothesis::mesh, engine/gpu_mesh_table.h), so a batch may
// mix meshes in any order at no extra submissions or dispatches.
//
// Two rasterisers fill it, with the same conventions as the CPU reference (engine/cpu_raster.h):
//  - kCompute: compute passes: one workgroup per hypothesis loops over its mesh's vertices to
//    transform and project them, another over its triangles to rasterise them, an indirect
//    pass takes the few triangles that need clipping, and another the large ones, in units
//    (llvmpipe's loop limit: shaders/raster_fill.glsl). On llvmpipe it is several times faster
//    than the fixed-function path, whose triangle setup is single-threaded. A mixed batch needs
//    no sorting: each workgroup reads its own mesh's entry.
//
// Scoring alone (IoU, centroid, box) has a faster path without this buffer:
// engine/silhouette_stats.h.
//  - kPipeline: the fixed-function pipeline, instanced into the tiles of an attachment-less
//    atlas (engine/atlas.h), the fragment shader writing the buffer. The conventional baseline,
//    and the natural choice on real GPUs for large triangles. One instanced draw per run of
//    consecutive hypotheses with the same mesh (one draw for a one-mesh batch).
//  - kPipelineLayers: the same with one framebuffer layer per hypothesis instead of atlas tiles
//    (needs shaderOutputLayer); kept to compare the two layouts (docs/engine.md).
#pragma once

#include <span>
#include <string>
#include <vector>

#include "engine/atlas.h"
#include "engine/geometry.h"
#include "engine/gpu_mesh_table.h"
#include "engine/vk/pipelines.h"

namespace posefree {

enum class Rasterizer { kCompute, kPipeline, kPipelineLayers };
Rasterizer parse_rasterizer(const std::string& name);  // "compute" | "pipeline" | "pipeline_layers"
std::string to_string(Rasterizer r);

struct RendererOptions {
  int width = 128;                         // raster width of each hypothesis (pixels)
  int height = 128;                        // raster height of each hypothesis (pixels)
  int max_batch = 256;                     // hypotheses per submission the buffers are sized for
  Rasterizer rasterizer = Rasterizer::kCompute;
  float near_mm = kDefaultNearMm;          // near clipping plane (mm)
};

class BatchRenderer {
 public:
  // Throws std::invalid_argument (bad sizes) or vulkan::VulkanError (too large for the device),
  // with the sizes in the message.
  BatchRenderer(vulkan::Context& ctx, const RendererOptions& options);

  // Largest max_batch whose visibility buffer this device can hold at width x height (>= 1
  // unless even one hypothesis does not fit).
  static int max_batch_for(const vulkan::Context& ctx, int width, int height);

  // Records the rasterisation of `hypotheses` (1..max_batch, valid poses and intrinsics, each
  // naming a mesh of `meshes`: 0 <= mesh < meshes.size()) into `cmd`; afterwards the visibility
  // buffer is ready for compute passes and copies. Bad input throws std::invalid_argument naming
  // the hypothesis. One record() per submission (vulkan::Context::submit_and_wait): a second
  // throws std::logic_error. `meshes` must outlive the submission and any export of it.
  void record(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes,
              std::span<const Hypothesis> hypotheses);

  const RendererOptions& options() const { return options_; }
  int batch_size() const { return batch_size_; }  // hypotheses of the last record()
  int max_target() const { return max_target_; }  // largest target index of the last batch
  const GpuMeshTable* last_mesh() const { return last_mesh_; }  // the table of the last record()
  const vulkan::Buffer& hypotheses() const { return hypotheses_; }
  const vulkan::Buffer& visibility() const { return visibility_; }
  // Device memory this renderer holds (its scratch buffers grow with the meshes drawn).
  vk::DeviceSize memory_bytes() const;
  // Unique for the process lifetime, so that caches keyed by renderer cannot mistake a new
  // renderer at a reused address for an old one.
  uint64_t id() const { return id_; }

 private:
  void create_compute_rasterizer(vulkan::Context& ctx);
  void create_pipeline_rasterizer(vulkan::Context& ctx);
  void write_hypotheses(const GpuMeshTable& meshes, std::span<const Hypothesis> hypotheses);
  void record_compute(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes);
  int hypotheses_per_pass(const GpuMeshTable& meshes);
  void record_pipeline(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes);

  RendererOptions options_;
  uint64_t id_ = 0;
  uint64_t recorded_in_submission_ = ~uint64_t(0);
  int batch_size_ = 0;
  int max_target_ = -1;
  std::vector<int> batch_meshes_;  // mesh of each hypothesis of the last batch
  uint32_t batch_vertices_ = 0;    // largest vertex count among the last batch's meshes
  uint32_t batch_triangles_ = 0;   // and triangle count
  const GpuMeshTable* last_mesh_ = nullptr;
  vulkan::Buffer hypotheses_;
  vulkan::Buffer visibility_;
  // kCompute
  vulkan::Context* ctx_ = nullptr;
  vulkan::ComputeKernel transform_, raster_, clip_, large_;
  vulkan::Buffer screen_vertices_;  // [hypotheses per pass][batch_vertices_] ScreenVertexGpu
  vulkan::Buffer clip_list_;        // indirect dispatch args, count, (hypothesis, triangle) pairs
  vulkan::Buffer large_list_;       // the same for raster_large.comp (shaders/raster_fill.glsl)
  uint64_t bound_mesh_id_ = 0;  // GpuMeshTable::id() the compute descriptors point at
  // kPipeline
  AtlasGeometry atlas_;
  vulkan::DescriptorSet descriptors_;
  vk::raii::PipelineLayout layout_{nullptr};
  vk::raii::Pipeline pipeline_{nullptr};
};

}  // namespace posefree
