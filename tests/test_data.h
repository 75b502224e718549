// The dataset the environment's tests run on: the LM-O sample where it is (real frames; object
// 1, the ape), else a small synthetic BOP dataset of the shipped toy figure (object 1) that the
// library's own generator (envs/synth.h, `posefree synth`) writes once per test binary into a
// temporary folder. So the BatchEnv, MaskScorer, search refiner and episode tests run on any
// clone; tests that assert facts of LM-O itself keep POSEFREE_SKIP_WITHOUT_LMO().
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

#include "envs/bop_dataset.h"
#include "envs/synth.h"
#include "tests/lmo_data.h"
#include "tests/vk_test_env.h"

namespace posefree::testing {

struct TestData {
  std::filesystem::path root;
  std::string split;
  bool real = false;  // the LM-O sample, not the synthetic fixture
};

inline const TestData& test_data() {
  struct Fixture {
    TestData data;
    Fixture() {
      if (have_lmo()) {
        data = {lmo_dir(), "test", true};
        return;
      }
      data = {std::filesystem::temp_directory_path() / ("posefree_test_data_" + std::to_string(getpid())), "train"};
      SynthConfig c;
      c.mesh = std::filesystem::path(POSEFREE_ASSETS_DIR) / "toy_figure.ply";
      c.obj_id = 1;
      c.out = data.root;
      c.overwrite = true;
      c.images = 24;
      c.seed = 3;
      c.lighting = true;
      write_synthetic_dataset(shared_context(), c);
    }
    ~Fixture() {
      std::error_code ignored;
      if (!data.real) std::filesystem::remove_all(data.root, ignored);
    }
  };
  static const Fixture fixture;
  return fixture.data;
}

// Object 1 of the test data (the ape, or the toy figure), its annotations at least
// min_visib_fract visible.
inline BopDataset open_test_dataset(double min_visib_fract = 0.8) {
  return BopDataset::open({.root = test_data().root, .split = test_data().split, .objects = {1},
                           .min_visib_fract = min_visib_fract});
}

}  // namespace posefree::testing
