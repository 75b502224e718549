#include "engine/mask_readback.h"

#include <stdexcept>
#include <string>

namespace posefree {
namespace {
using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
}  // namespace

MaskReadback::MaskReadback(vulkan::Context& ctx, const BatchRenderer& renderer)
    : renderer_(renderer),
      host_(ctx, renderer.visibility().size(), vk::BufferUsageFlagBits::eTransferDst,
            vulkan::Buffer::Memory::kHostRead, "visibility read-back buffer") {}

void MaskReadback::record(const vk::raii::CommandBuffer& cmd) {
  const auto& opt = renderer_.options();
  const vk::DeviceSize bytes =
      vk::DeviceSize(renderer_.batch_size()) * opt.width * opt.height * sizeof(uint64_t);
  vulkan::memory_barrier(cmd, S::eComputeShader | S::eFragmentShader, A::eShaderStorageWrite,
                         S::eCopy, A::eTransferRead);
  cmd.copyBuffer(renderer_.visibility().handle(), host_.handle(), vk::BufferCopy{0, 0, bytes});
  copied_ = renderer_.batch_size();
  vulkan::memory_barrier(cmd, S::eCopy, A::eTransferWrite, S::eHost, A::eHostRead);
}

std::vector<uint8_t> MaskReadback::mask(int i) const {
  if (i < 0 || i >= copied_)
    throw std::out_of_range("mask read-back: image " + std::to_string(i) + " of a batch of " +
                            std::to_string(copied_));
  host_.invalidate();
  const auto& opt = renderer_.options();
  const size_t pixels = size_t(opt.width) * opt.height;
  const uint64_t* words = host_.mapped<const uint64_t>().data() + i * pixels;
  std::vector<uint8_t> out(pixels);
  for (size_t p = 0; p < pixels; ++p) out[p] = words[p] != 0 ? 255 : 0;
  return out;
}

}  // namespace posefree
