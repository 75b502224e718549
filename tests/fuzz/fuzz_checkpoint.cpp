// Checkpoints and policy files (train/checkpoint.h) as refine --checkpoint and eval read them:
// a LibTorch archive (a zip of pickles and tensors) holding the configuration and the network.
#include "tests/fuzz/fuzz_input.h"
#include "train/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return posefree::fuzz::parse_one([&] {
    (void)posefree::load_policy(posefree::fuzz::write_input("policy.pt", data, size));
  });
}
