// BOP results CSV (scene_id,im_id,obj_id,score,R,t,time), as refine --init and eval --results
// read it (envs/bop_results.h).
#include <sstream>
#include <string>

#include "envs/bop_results.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return posefree::fuzz::parse_one([&] {
    std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
    (void)posefree::read_bop_results(in, "results.csv");
  });
}
