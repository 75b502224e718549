// The synthetic generator writes a BOP dataset that the reader opens, whose masks are exactly
// the renders of its poses, whose boxes and visible fractions are those of the masks, whose
// colour images show the object's shading inside the mask, and which a seed reproduces.
#include "envs/synth.h"

#include <gtest/gtest.h>

#include "tests/scratch_dir.h"
#include <unistd.h>

#include <fstream>
#include <functional>
#include <iterator>
#include <set>

#include "engine/image_io.h"
#include "envs/bop_dataset.h"
#include "tests/gpu_test_util.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

const fs::path kToy = POSEFREE_ASSETS_DIR "/toy_figure.ply";

const Mesh& toy() {
  static const Mesh mesh = load_mesh(kToy);
  return mesh;
}

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class SynthTest : public testing::VulkanTest {
 protected:

  // 12 small images in batches of 5 (the last one partial), the object near enough to be
  // some 30-60 px across and, with the default margin, sometimes cut by the border.
  SynthConfig small(const std::string& name) const {
    SynthConfig c;
    c.mesh = kToy;
    c.out = dir_ / name;
    c.images = 12;
    c.width = 160;
    c.height = 120;
    c.K = linemod_camera(160, 120);
    c.min_distance_mm = 300;
    c.max_distance_mm = 600;
    c.seed = 7;
    c.batch = 5;
    return c;
  }

  testing::ScratchDir scratch_{"posefree_synth"};
  const fs::path dir_ = scratch_.path();
};

std::vector<Hypothesis> hypotheses(const std::vector<SynthAnnotation>& annotations,
                                   const Intrinsics& K) {
  std::vector<Hypothesis> out;
  for (const SynthAnnotation& a : annotations) out.push_back({a.pose, K, -1});
  return out;
}

TEST_F(SynthTest, DatasetReadsBackAndMatchesFreshRenders) {
  const SynthConfig cfg = small("data");
  std::vector<int> reports;
  const auto written = write_synthetic_dataset(ctx(), cfg, [&](int done, int total) {
    EXPECT_EQ(total, 12);
    reports.push_back(done);
  });
  EXPECT_EQ(reports, (std::vector<int>{0, 5, 10, 12}));  // the start, then each batch of 5
  ASSERT_EQ(written.size(), 12u);

  const BopDataset dataset = BopDataset::open({.root = cfg.out, .split = "train"});
  ASSERT_EQ(dataset.images().size(), 12u);
  ASSERT_EQ(dataset.objects().size(), 1u);
  const BopObjectInfo& object = dataset.objects().at(1);
  EXPECT_DOUBLE_EQ(object.diameter_mm, mesh_diameter(toy()));
  const Bounds bounds = mesh_bounds(toy());
  EXPECT_DOUBLE_EQ(object.min.x, bounds.min.x);
  EXPECT_DOUBLE_EQ(object.size.z, double(bounds.max.z) - bounds.min.z);
  EXPECT_EQ(read_bytes(object.model), read_bytes(kToy));

  // The same poses rendered afresh: at the image's size, and padded by half an image each side.
  const auto fresh = testing::render_on_gpu(ctx(), toy(), hypotheses(written, cfg.K), 160, 120,
                                            Rasterizer::kCompute, /*color=*/true);
  const Intrinsics padded_K = crop_intrinsics(cfg.K, Window{-80, -60, 320, 240}, 320, 240);
  const auto whole = testing::render_on_gpu(ctx(), toy(), hypotheses(written, padded_K), 320, 240);

  const size_t pixels = 160 * 120;
  int cut = 0;
  for (int i = 0; i < 12; ++i) {
    SCOPED_TRACE("image " + std::to_string(i));
    const BopImage& image = dataset.images()[i];
    EXPECT_EQ(image.scene_id, 1);
    EXPECT_EQ(image.im_id, i);
    EXPECT_EQ(image.width, 160);
    EXPECT_EQ(image.height, 120);
    EXPECT_EQ(image.K.fx, cfg.K.fx);
    EXPECT_EQ(image.K.cy, cfg.K.cy);
    ASSERT_EQ(image.annotations.size(), 1u);
    const BopAnnotation& a = image.annotations[0];
    EXPECT_EQ(a.obj_id, 1);
    // JSON keeps every double exactly.
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(a.pose.t[c], written[i].pose.t[c]);
      for (int r = 0; r < 3; ++r) EXPECT_EQ(a.pose.R[c][r], written[i].pose.R[c][r]);
    }

    const std::span<const uint8_t> mask(fresh.mask.data() + i * pixels, pixels);
    ASSERT_FALSE(a.mask_visib.empty());
    const Image8 mask_file = read_image(a.mask_visib, 1);
    EXPECT_TRUE(std::equal(mask.begin(), mask.end(), mask_file.pixels.begin(),
                           mask_file.pixels.end()))
        << "mask_visib differs from a fresh render of its pose";
    const MaskStats visible = compute_mask_stats(mask, {}, 160, 120);
    ASSERT_TRUE(visible.bbox);
    EXPECT_EQ(a.bbox_visib, *visible.bbox);

    // Inside the mask the colour image is the object's shaded colour, up to the noise.
    const Image8 rgb = read_image(image.rgb, 3);
    const uint8_t* colour = fresh.color.data() + i * pixels * 3;
    int worst = 0;
    for (size_t p = 0; p < pixels; ++p)
      if (mask[p])
        for (int ch = 0; ch < 3; ++ch)
          worst = std::max(worst, std::abs(int(rgb.pixels[3 * p + ch]) - colour[3 * p + ch]));
    EXPECT_LE(worst, cfg.noise_amplitude);

    // The whole silhouette lies inside the padded raster, and visibility is measured against it.
    const std::span<const uint8_t> whole_mask(whole.mask.data() + i * 4 * pixels, 4 * pixels);
    const MaskStats all = compute_mask_stats(whole_mask, {}, 320, 240);
    ASSERT_TRUE(all.bbox);
    EXPECT_GT(all.bbox->x, 0);
    EXPECT_GT(all.bbox->y, 0);
    EXPECT_LT(all.bbox->x + all.bbox->width, 320);
    EXPECT_LT(all.bbox->y + all.bbox->height, 240);
    EXPECT_EQ(a.bbox_obj, (BoundingBox{all.bbox->x - 80, all.bbox->y - 60, all.bbox->width,
                                       all.bbox->height}));
    EXPECT_DOUBLE_EQ(a.visib_fract, std::min(1.0, double(visible.area) / all.area));
    EXPECT_EQ(written[i].px_count_all, all.area);
    cut += a.visib_fract < 1;
  }
  // This seed covers both cases: objects wholly in view and objects cut by the border.
  EXPECT_GT(cut, 0);
  EXPECT_LT(cut, 12);
}

TEST_F(SynthTest, SeedDecidesTheDatasetWhateverTheBatch) {
  SynthConfig a = small("a"), b = small("b"), c = small("c");
  b.batch = 12;
  c.seed = 8;
  write_synthetic_dataset(ctx(), a);
  write_synthetic_dataset(ctx(), b);
  write_synthetic_dataset(ctx(), c);
  const fs::path scene = fs::path("train") / "000001";
  for (const char* file : {"scene_gt.json", "scene_gt_info.json", "scene_camera.json",
                           "rgb/000007.png", "mask_visib/000011_000000.png"})
    EXPECT_EQ(read_bytes(a.out / scene / file), read_bytes(b.out / scene / file)) << file;
  EXPECT_NE(read_bytes(a.out / scene / "scene_gt.json"), read_bytes(c.out / scene / "scene_gt.json"));
  EXPECT_NE(read_bytes(a.out / scene / "rgb/000000.png"), read_bytes(c.out / scene / "rgb/000000.png"));
}

// Each bad setting is refused with a message that names it, before anything is written.
TEST_F(SynthTest, BadConfigIsRefusedBeforeWriting) {
  const fs::path obj = dir_ / "figure.obj";
  std::ofstream(obj) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  struct Case {
    const char* what;
    std::function<void(SynthConfig&)> change;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"no images", [](SynthConfig& c) { c.images = 0; }, "images must be"},
      {"zero width", [](SynthConfig& c) { c.width = 0; }, "image size must be positive"},
      {"huge image", [](SynthConfig& c) { c.width = c.height = 1000; }, "too large"},
      {"object id", [](SynthConfig& c) { c.obj_id = 0; }, "obj_id"},
      {"distances", [](SynthConfig& c) { c.max_distance_mm = 100; }, "distances"},
      {"margin", [](SynthConfig& c) { c.centre_margin = 1.5; }, "centre_margin"},
      {"noise", [](SynthConfig& c) { c.noise_amplitude = -1; }, "noise_amplitude"},
      {"batch", [](SynthConfig& c) { c.batch = 0; }, "batch"},
      {"bad K", [](SynthConfig& c) { c.K.fx = 0; }, "K must"},
      {"missing mesh", [](SynthConfig& c) { c.mesh = "/no/such/mesh.ply"; }, "not found"},
      {"not a PLY", [&](SynthConfig& c) { c.mesh = obj; }, "only PLY"},
      {"object too near", [](SynthConfig& c) { c.min_distance_mm = c.max_distance_mm = 40; },
       "too large for a 160x120 image"},
  };
  for (const Case& test : cases) {
    SynthConfig c = small("out");
    test.change(c);
    try {
      write_synthetic_dataset(ctx(), c);
      ADD_FAILURE() << test.what << ": no error";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(test.message), std::string::npos)
          << test.what << ": " << e.what();
    }
    EXPECT_FALSE(fs::exists(c.out)) << test.what;
  }

  // A camera so long that the object, over 400 px across, never fits the 320 px padded raster.
  SynthConfig zoomed = small("out");
  zoomed.K.fx = zoomed.K.fy = 2000;
  zoomed.min_distance_mm = zoomed.max_distance_mm = 300;
  zoomed.centre_margin = 0.1;
  try {
    write_synthetic_dataset(ctx(), zoomed);
    ADD_FAILURE() << "an object that never fits: no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("pose draws"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(zoomed.out));
}

TEST_F(SynthTest, ExistingOutputNeedsOverwrite) {
  SynthConfig c = small("out");
  c.images = 3;
  fs::create_directories(c.out / "train" / "000002");
  std::ofstream(c.out / "notes.txt") << "mine";
  std::ofstream(c.out / "train" / "000002" / "stale.json") << "{}";
  try {
    write_synthetic_dataset(ctx(), c);
    ADD_FAILURE() << "non-empty output: no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("not empty"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(c.out / "train" / "000002" / "stale.json"));

  c.overwrite = true;
  write_synthetic_dataset(ctx(), c);
  EXPECT_FALSE(fs::exists(c.out / "train" / "000002"));   // train/ is replaced
  EXPECT_EQ(read_bytes(c.out / "notes.txt"), "mine");      // everything else is left alone
  EXPECT_EQ(BopDataset::open({.root = c.out, .split = "train"}).images().size(), 3u);

  SynthConfig file = small("a_file");
  std::ofstream(file.out) << "x";
  EXPECT_THROW(write_synthetic_dataset(ctx(), file), std::invalid_argument);
}

// Backgrounds are reproducible, differ between draws, and are far from flat.
TEST(SynthBackground, VariedAndReproducible) {
  std::mt19937 a(3), b(3), c(4);
  const Image8 x = random_background(160, 120, a), y = random_background(160, 120, b),
               z = random_background(160, 120, c);
  ASSERT_EQ(x.pixels.size(), 160u * 120 * 3);
  EXPECT_EQ(x.pixels, y.pixels);
  EXPECT_NE(x.pixels, z.pixels);
  for (int ch = 0; ch < 3; ++ch) {
    double sum = 0, sum2 = 0;
    for (size_t p = ch; p < x.pixels.size(); p += 3) {
      sum += x.pixels[p];
      sum2 += double(x.pixels[p]) * x.pixels[p];
    }
    const double n = 160.0 * 120, sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
    EXPECT_GT(sd, 15) << "channel " << ch;
  }
  std::set<uint32_t> colours;
  for (size_t p = 0; p < x.pixels.size(); p += 3)
    colours.insert(x.pixels[p] << 16 | x.pixels[p + 1] << 8 | x.pixels[p + 2]);
  EXPECT_GT(colours.size(), 1000u);
}

}  // namespace
}  // namespace posefree
