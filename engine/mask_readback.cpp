#include "engine/mask_readback.h"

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
  cmd.copyBuffer(renderer_.visibility().handle(), host_.handle(), vk::BufferCopy{0, 0, bytes});
  vulkan::memory_barrier(cmd, S::eCopy, A::eTransferWrite, S::eHost, A::eHostRead);
}

std::vector<uint8_t> MaskReadback::mask(int i) const {
  host_.invalidate();
  const auto& opt = renderer_.options();
  const size_t pixels = size_t(opt.width) * opt.height;
  const uint64_t* words = host_.mapped<const uint64_t>().data() + i * pixels;
  std::vector<uint8_t> out(pixels);
  for (size_t p = 0; p < pixels; ++p) out[p] = words[p] != 0 ? 255 : 0;
  return out;
}

}  // namespace posefree
