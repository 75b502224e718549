// The training configuration (TOML, train/config.h): parsed and checked as posefree train does,
// then written back and parsed again, as a checkpoint stores and reads it.
#include <string>

#include "tests/fuzz/fuzz_input.h"
#include "train/config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return posefree::fuzz::parse_one([&] {
    const std::string text(reinterpret_cast<const char*>(data), size);
    const posefree::TrainConfig config = posefree::parse_train_config(text, "train.toml");
    (void)posefree::parse_train_config(posefree::to_toml(config), "train.toml (written back)");
  });
}
