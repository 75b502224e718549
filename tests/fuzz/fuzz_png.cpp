// Images as the dataset reader, the environment and render --target load them
// (engine/image_io.h): 8-bit PNG or JPEG in any channel count, and 16-bit PNG (BOP depth maps).
#include "engine/image_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = posefree::fuzz::write_input("image.png", data, size);
  posefree::fuzz::parse_one([&] { (void)posefree::read_image(path); });
  posefree::fuzz::parse_one([&] { (void)posefree::read_image(path, 1); });
  return posefree::fuzz::parse_one([&] {
    int width = 0, height = 0;
    (void)posefree::read_png16(path, width, height);
  });
}
