// The set of target masks kept on the device that hypotheses are compared against (each
// hypothesis names one by index). Targets come from host masks (files, segmentations) or are
// rendered from poses straight into their slots, so they never cross to the host. Each slot is
// kept twice: as bytes (the state's mask channel reads them) and as a bit mask (layout:
// shaders/gpu_layouts.h) that the fused silhouette statistics read 32 pixels at a time. Each
// slot also has an ignore region, a bit mask in the same layout (written by every upload, empty
// unless given, and cleared by a store): where
// the target's object may be hidden by something else (other objects' visible parts, in a
// segmentation), so that the reductions leave rendered pixels there out of the union
// (compute_mask_stats in engine/mask_stats.h is the reference).
#pragma once

#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "engine/image_export.h"

namespace posefree {

class TargetMasks {
 public:
  // `capacity` targets of width x height bytes each (nonzero = inside).
  TargetMasks(vulkan::Context& ctx, int width, int height, int capacity);

  // Uploads masks.size() / (width * height) masks into slots first_slot, first_slot + 1, ...
  // and their ignore regions: `ignore` holds as many masks (nonzero = ignored; pixels inside the
  // target are never ignored), or is empty for none.
  void upload(int first_slot, std::span<const uint8_t> masks, std::span<const uint8_t> ignore = {});
  // Records a copy of the masks of the renderer's last batch into slots first_slot + i (so:
  // render the target poses, then call this in the same submission), bit masks included; their
  // ignore regions are cleared.
  void record_store(const vk::raii::CommandBuffer& cmd, const BatchRenderer& renderer,
                    int first_slot);

  int width() const { return width_; }
  int height() const { return height_; }
  int capacity() const { return capacity_; }
  int words_per_row() const { return (width_ + 31) / 32; }
  const vulkan::Buffer& buffer() const { return pixels_; }  // [capacity][height][width] bytes
  const vulkan::Buffer& bits() const { return bits_; }      // [capacity][height][words_per_row]
  const vulkan::Buffer& ignore_bits() const { return ignore_bits_; }  // the same layout

 private:
  void check_slots(int first_slot, int count) const;

  vulkan::Context& ctx_;
  int width_, height_, capacity_;
  vulkan::Buffer pixels_;
  vulkan::Buffer bits_;
  vulkan::Buffer ignore_bits_;
  vulkan::ComputeKernel pack_;  // bytes -> bits on the device, for stored (rendered) targets
  // The store is the image export's mask resolve writing into this set; one per renderer seen.
  std::vector<std::pair<uint64_t, std::unique_ptr<ImageExporter>>> stores_;  // by renderer id
};

}  // namespace posefree
