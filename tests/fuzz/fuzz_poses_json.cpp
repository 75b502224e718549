// POSES.json, the hypotheses file of `posefree render` (tools/poses_file.h).
#include "tests/fuzz/fuzz_input.h"
#include "tools/poses_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return posefree::fuzz::parse_one([&] {
    (void)posefree::read_poses_file(posefree::fuzz::write_input("poses.json", data, size));
  });
}
