// The synthetic generator writes a BOP dataset that the reader opens, whose masks are exactly
// the renders of its poses, whose boxes and visible fractions are those of the masks, whose
// colour images show the object's shading inside the mask, and which a seed reproduces. Scenes
// of several objects are the depth composite of their instances' renders, occluders hide what
// they cover, a random light changes colours alone, and rotations drawn from a dataset stay
// near its own.
#include "envs/synth.h"

#include <gtest/gtest.h>

#include "tests/scratch_dir.h"
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <set>

#include <fmt/format.h>

#include "engine/cpu_raster.h"
#include "engine/image_io.h"
#include "envs/bop_dataset.h"
#include "tests/gpu_test_util.h"
#include "tests/lmo_data.h"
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
  // A configuration change that write_synthetic_dataset must refuse before writing anything,
  // with a message containing `message`.
  struct BadConfig {
    const char* what;
    std::function<void(SynthConfig&)> change;
    const char* message;
    bool needs_lmo = false;
  };
  void expect_refused(const std::vector<BadConfig>& cases) {
    for (const BadConfig& test : cases) {
      if (test.needs_lmo && !testing::have_lmo()) continue;
      SynthConfig c = small("out");
      test.change(c);
      try {
        write_synthetic_dataset(ctx(), c);
        ADD_FAILURE() << test.what << ": no error";
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find(test.message), std::string::npos) << test.what << ": " << e.what();
      }
      EXPECT_FALSE(fs::exists(c.out)) << test.what;
    }
  }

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
  expect_refused({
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
  });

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

// ---- scenes of several objects ----

// Every file under `root`, by path relative to it, with its bytes.
std::map<std::string, std::string> files_under(const fs::path& root) {
  std::map<std::string, std::string> out;
  for (const auto& entry : fs::recursive_directory_iterator(root))
    if (entry.is_regular_file()) out[fs::relative(entry.path(), root).string()] = read_bytes(entry.path());
  return out;
}

// FNV-1a, to pin a file's bytes in a test.
uint64_t fnv1a(const std::string& bytes) {
  uint64_t h = 14695981039346656037ull;
  for (const unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
  return h;
}

// The meshes a dataset's objects were drawn from, and each annotation's index among them.
struct SceneMeshes {
  std::vector<Mesh> meshes;
  std::map<int, int> index;  // obj_id -> position in meshes
};

SceneMeshes scene_meshes(const BopDataset& dataset) {
  SceneMeshes out;
  for (const auto& [id, object] : dataset.objects()) {
    out.index[id] = int(out.meshes.size());
    out.meshes.push_back(load_mesh(object.model));
  }
  return out;
}

// Per pixel, 1 + the annotation whose surface is nearest (ties: the earlier one), 0 for none:
// the composite recomputed from independent renders of each instance alone.
std::vector<uint8_t> nearest_of(std::span<const std::span<const uint8_t>> masks,
                                std::span<const std::span<const float>> depths) {
  std::vector<uint8_t> owner(masks[0].size(), 0);
  std::vector<float> nearest(masks[0].size(), std::numeric_limits<float>::infinity());
  for (size_t j = 0; j < masks.size(); ++j)
    for (size_t p = 0; p < owner.size(); ++p)
      if (masks[j][p] && depths[j][p] < nearest[p]) {
        owner[p] = uint8_t(j + 1);
        nearest[p] = depths[j][p];
      }
  return owner;
}

std::vector<uint8_t> where(std::span<const uint8_t> owner, size_t j) {
  std::vector<uint8_t> mask(owner.size());
  for (size_t p = 0; p < owner.size(); ++p) mask[p] = owner[p] == j + 1 ? 255 : 0;
  return mask;
}

size_t count_set(std::span<const uint8_t> mask) {
  return size_t(std::count_if(mask.begin(), mask.end(), [](uint8_t v) { return v != 0; }));
}

class SynthScenesTest : public SynthTest {
 protected:
  // 6 images of 3 of the four LM-O objects ape, can, cat and driller at 256x192, near enough to
  // be 30-90 px across, in batches of 4 (the last one partial).
  SynthConfig lmo_scenes(const std::string& name) const {
    SynthConfig c = small(name);
    c.mesh.clear();
    c.models = testing::lmo_dir() / "models";
    c.objects = {1, 5, 6, 8};
    c.per_image = 3;
    c.images = 6;
    c.width = 256;
    c.height = 192;
    c.K = linemod_camera(256, 192);
    c.min_distance_mm = 450;
    c.max_distance_mm = 800;
    c.seed = 11;
    c.batch = 4;
    return c;
  }

  // Checks what a scene dataset must hold: every annotation in BOP's conventions, its mask the
  // render of its pose alone, its mask_visib the part of that render where it is the nearest of
  // its image's instances (recomputed from fresh GPU renders exactly, and from the CPU
  // reference up to its usual edge pixels), its numbers those of the masks. Returns how many
  // instances something else hid in part.
  int check_scene_dataset(const SynthConfig& cfg, const std::vector<SynthAnnotation>& written) {
    const BopDataset dataset = BopDataset::open({.root = cfg.out, .split = "train"});
    EXPECT_EQ(int(dataset.images().size()), cfg.images);
    const SceneMeshes m = scene_meshes(dataset);
    std::vector<Hypothesis> hyps;
    for (const SynthAnnotation& a : written) hyps.push_back({a.pose, cfg.K, -1, m.index.at(a.obj_id)});
    const auto gpu = testing::render_on_gpu(ctx(), m.meshes, hyps, cfg.width, cfg.height);
    const auto cpu = cpu_rasterize(m.meshes, hyps, cfg.width, cfg.height);
    const size_t pixels = size_t(cfg.width) * cfg.height;
    const auto gpu_mask = [&](size_t k) { return std::span(gpu.mask).subspan(k * pixels, pixels); };
    const auto gpu_depth = [&](size_t k) { return std::span(gpu.depth).subspan(k * pixels, pixels); };

    int hidden = 0;
    size_t k = 0;  // annotation index in `written`
    for (const BopImage& image : dataset.images()) {
      SCOPED_TRACE("image " + std::to_string(image.im_id));
      const size_t n = image.annotations.size();
      EXPECT_EQ(int(n), std::min(cfg.per_image, int(m.meshes.size())));
      std::vector<std::span<const uint8_t>> masks, cpu_masks;
      std::vector<std::span<const float>> depths, cpu_depths;
      std::set<int> ids;
      for (size_t j = 0; j < n; ++j) {
        const BopAnnotation& a = image.annotations[j];
        EXPECT_EQ(a.gt_index, int(j));
        EXPECT_EQ(a.obj_id, written[k + j].obj_id);
        EXPECT_EQ(written[k + j].gt_index, int(j));
        ids.insert(a.obj_id);
        masks.push_back(gpu_mask(k + j));
        depths.push_back(gpu_depth(k + j));
        cpu_masks.push_back(cpu.mask_of(int(k + j)));
        cpu_depths.push_back(cpu.depth_of(int(k + j)));
      }
      EXPECT_EQ(ids.size(), n) << "an image shows an object twice";
      const std::vector<uint8_t> owner = nearest_of(masks, depths);
      const std::vector<uint8_t> cpu_owner = nearest_of(cpu_masks, cpu_depths);
      for (size_t j = 0; j < n; ++j, ++k) {
        SCOPED_TRACE("annotation " + std::to_string(j));
        const BopAnnotation& a = image.annotations[j];
        if (a.mask.empty() || a.mask_visib.empty()) {
          ADD_FAILURE() << "no mask/ or mask_visib/ file";
          continue;
        }
        const Image8 mask = read_image(a.mask, 1), visib = read_image(a.mask_visib, 1);
        EXPECT_EQ(mask.pixels, std::vector<uint8_t>(masks[j].begin(), masks[j].end()))
            << "mask/ is not the instance's unoccluded render";
        const std::vector<uint8_t> expected = where(owner, j);
        EXPECT_EQ(visib.pixels, expected) << "mask_visib is not the depth-composited visible part";
        const auto against_cpu = testing::compare_masks(visib.pixels, where(cpu_owner, j));
        EXPECT_LE(against_cpu.differing, 4 + against_cpu.union_pixels / 100)
            << "mask_visib is far from the CPU reference's composite";

        const SynthAnnotation& w = written[k];
        const MaskStats visible = compute_mask_stats(expected, {}, cfg.width, cfg.height);
        EXPECT_EQ(w.px_count_visib, visible.area);
        EXPECT_EQ(w.bbox_visib, visible.bbox);
        if (visible.bbox) {
          EXPECT_EQ(a.bbox_visib, *visible.bbox);
        }
        EXPECT_GE(a.visib_fract, 0.0);
        EXPECT_LE(a.visib_fract, 1.0);
        EXPECT_DOUBLE_EQ(a.visib_fract, std::min(1.0, double(visible.area) / w.px_count_all));
        // Losing pixels to a nearer instance (or an occluder) shows in visib_fract.
        if (count_set(mask.pixels) > visible.area + 1) {
          ++hidden;
          EXPECT_LT(a.visib_fract, 1.0);
        }
      }
    }
    EXPECT_EQ(k, written.size());
    return hidden;
  }
};

// Two objects from explicit meshes (the toy figure under two ids), which needs no LM-O.
TEST_F(SynthScenesTest, TwoMeshesComposeByDepth) {
  SynthConfig cfg = small("pair");
  cfg.meshes = {{kToy, 3}, {kToy, 7}};
  cfg.per_image = 2;
  cfg.width = 200;
  cfg.height = 150;
  cfg.K = linemod_camera(200, 150);
  cfg.min_distance_mm = 250;
  cfg.max_distance_mm = 400;
  cfg.max_overlap = 0.8;
  const auto written = write_synthetic_dataset(ctx(), cfg);
  ASSERT_EQ(written.size(), 24u);
  const BopDataset dataset = BopDataset::open({.root = cfg.out, .split = "train"});
  ASSERT_EQ(dataset.objects().size(), 2u);
  EXPECT_EQ(read_bytes(dataset.objects().at(7).model), read_bytes(kToy));
  EXPECT_DOUBLE_EQ(dataset.objects().at(3).diameter_mm, mesh_diameter(toy()));
  EXPECT_GT(check_scene_dataset(cfg, written), 0) << "no instance of this seed hides another";
}

TEST_F(SynthScenesTest, LmoScenesComposeByDepth) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const SynthConfig cfg = lmo_scenes("lmo");
  std::vector<int> reports;
  const auto written = write_synthetic_dataset(ctx(), cfg, [&](int done, int) { reports.push_back(done); });
  EXPECT_EQ(reports, (std::vector<int>{0, 4, 6}));
  ASSERT_EQ(written.size(), 18u);
  const BopDataset dataset = BopDataset::open({.root = cfg.out, .split = "train"});
  EXPECT_EQ(dataset.objects().size(), 4u);
  for (const auto& [id, object] : dataset.objects())
    EXPECT_EQ(read_bytes(object.model), read_bytes(cfg.models / fmt::format("obj_{:06d}.ply", id)));
  EXPECT_GT(check_scene_dataset(cfg, written), 0) << "no instance of this seed hides another";

  // No two instances' boxes overlap by much more than max_overlap of the smaller (the draw
  // bounds the boxes of the projected vertices; the raster's boxes differ by a pixel or so).
  for (size_t i = 0; i < written.size(); i += 3)
    for (size_t a = i; a < i + 3; ++a)
      for (size_t b = a + 1; b < i + 3; ++b) {
        const BoundingBox& p = *written[a].bbox_obj;
        const BoundingBox& q = *written[b].bbox_obj;
        const int w = std::min(p.x + p.width, q.x + q.width) - std::max(p.x, q.x);
        const int h = std::min(p.y + p.height, q.y + q.height) - std::max(p.y, q.y);
        const double smaller = std::min(p.width * p.height, q.width * q.height);
        EXPECT_LE(std::max(0, w) * std::max(0, h) / smaller, cfg.max_overlap + 0.1) << a << " " << b;
      }
}

// The same seed gives the same files, every option on and whatever the batch.
TEST_F(SynthScenesTest, SeedDecidesEveryFileWithEveryOption) {
  POSEFREE_SKIP_WITHOUT_LMO();
  SynthConfig a = lmo_scenes("a");
  a.images = 4;
  a.occluders = 2;
  a.lighting = true;
  a.rotations = testing::lmo_dir();
  SynthConfig b = a;
  b.out = dir_ / "b";
  b.batch = 1;
  write_synthetic_dataset(ctx(), a);
  write_synthetic_dataset(ctx(), b);
  const auto x = files_under(a.out), y = files_under(b.out);
  EXPECT_EQ(x.size(), 1u + 5 + 3 + 4 * (1 + 1 + 3 + 3));  // camera, models, scene files; per image rgb, depth, masks
  for (const auto& [name, bytes] : x) {
    ASSERT_TRUE(y.count(name)) << name;
    EXPECT_TRUE(bytes == y.at(name)) << name;
  }
  EXPECT_EQ(x.size(), y.size());
}

// One object per image, as before scenes had several: the poses and cameras are those the
// generator drew for this seed before (the hashes of scene_gt.json and scene_camera.json, which
// depend on no device, were recorded with it; scene_camera.json's again when its depth_scale
// became 0.1 for the depth maps), and mask/ equals mask_visib/, and the depth map is the mask's
// depth.
TEST_F(SynthTest, OneObjectDatasetIsUnchanged) {
  SynthConfig c = small("one");
  write_synthetic_dataset(ctx(), c);
  const fs::path scene = c.out / "train" / "000001";
  EXPECT_EQ(fnv1a(read_bytes(scene / "scene_gt.json")), 0xb174839f4095e931ull);
  EXPECT_EQ(fnv1a(read_bytes(scene / "scene_camera.json")), 0xc8dead6357b37051ull);
  for (int i = 0; i < c.images; ++i) {
    const std::string name = fmt::format("{:06d}_000000.png", i);
    EXPECT_EQ(read_bytes(scene / "mask" / name), read_bytes(scene / "mask_visib" / name)) << name;
    int w = 0, h = 0;
    const auto depth = read_png16(scene / "depth" / fmt::format("{:06d}.png", i), w, h);
    const Image8 mask = read_image(scene / "mask_visib" / name, 1);
    ASSERT_EQ(depth.size(), mask.pixels.size());
    size_t disagree = 0;
    for (size_t p = 0; p < depth.size(); ++p) disagree += (depth[p] > 0) != (mask.pixels[p] > 0);
    EXPECT_EQ(disagree, 0u) << name;  // the object's depth where it is seen, 0 elsewhere
  }
}

// Occluders hide what they cover, from mask_visib and visib_fract, and change nothing else of
// the annotations: the same seed without them has the same poses and whole masks.
TEST_F(SynthScenesTest, OccludersHideWhatTheyCover) {
  POSEFREE_SKIP_WITHOUT_LMO();
  SynthConfig plain = lmo_scenes("plain");
  SynthConfig occluded = lmo_scenes("occluded");
  occluded.occluders = 3;
  const auto without = write_synthetic_dataset(ctx(), plain);
  const auto with = write_synthetic_dataset(ctx(), occluded);
  const fs::path p = plain.out / "train" / "000001", o = occluded.out / "train" / "000001";
  EXPECT_EQ(read_bytes(p / "scene_gt.json"), read_bytes(o / "scene_gt.json"));
  ASSERT_EQ(with.size(), without.size());
  size_t hidden_pixels = 0;
  int less_visible = 0;
  for (size_t k = 0; k < with.size(); ++k) {
    const std::string name = fmt::format("{:06d}_{:06d}.png", with[k].im_id, with[k].gt_index);
    SCOPED_TRACE(name);
    EXPECT_EQ(read_bytes(p / "mask" / name), read_bytes(o / "mask" / name));
    const Image8 a = read_image(p / "mask_visib" / name, 1), b = read_image(o / "mask_visib" / name, 1);
    for (size_t px = 0; px < a.pixels.size(); ++px) {
      EXPECT_FALSE(b.pixels[px] && !a.pixels[px]) << "an occluder uncovered pixel " << px;
      hidden_pixels += a.pixels[px] && !b.pixels[px];
    }
    EXPECT_EQ(with[k].px_count_visib, count_set(b.pixels));
    EXPECT_EQ(with[k].px_count_all, without[k].px_count_all);
    EXPECT_DOUBLE_EQ(with[k].visib_fract,
                     std::min(1.0, double(with[k].px_count_visib) / with[k].px_count_all));
    less_visible += with[k].visib_fract < without[k].visib_fract;
  }
  EXPECT_GT(hidden_pixels, 100u);
  EXPECT_GT(less_visible, 2);
  // BOP's reader agrees with what was returned.
  const BopDataset dataset = BopDataset::open({.root = occluded.out, .split = "train"});
  const auto annotations = dataset.annotations();
  ASSERT_EQ(annotations.size(), with.size());
  for (size_t k = 0; k < with.size(); ++k) EXPECT_DOUBLE_EQ(annotations[k]->visib_fract, with[k].visib_fract);
}

// A random light changes the objects' colours and nothing else: not the masks, the
// annotations, the background or the noise.
TEST_F(SynthScenesTest, RandomLightingChangesColoursNotMasks) {
  POSEFREE_SKIP_WITHOUT_LMO();
  SynthConfig plain = lmo_scenes("plain");
  SynthConfig lit = lmo_scenes("lit");
  lit.lighting = true;
  write_synthetic_dataset(ctx(), plain);
  write_synthetic_dataset(ctx(), lit);
  const auto x = files_under(plain.out), y = files_under(lit.out);
  ASSERT_EQ(x.size(), y.size());
  int images = 0;
  for (const auto& [name, bytes] : x) {
    if (name.find("/rgb/") == std::string::npos) {
      EXPECT_TRUE(bytes == y.at(name)) << name;
      continue;
    }
    ++images;
    const Image8 a = read_image(plain.out / name, 3), b = read_image(lit.out / name, 3);
    // Pixels of some object are those of any of its image's masks.
    std::vector<uint8_t> object(a.pixels.size() / 3, 0);
    const std::string im = fs::path(name).stem().string();
    for (int j = 0; j < plain.per_image; ++j) {
      const Image8 m = read_image(plain.out / "train/000001/mask_visib" / fmt::format("{}_{:06d}.png", im, j), 1);
      for (size_t p = 0; p < object.size(); ++p) object[p] |= m.pixels[p];
    }
    size_t inside = 0, changed_inside = 0, changed_outside = 0;
    for (size_t p = 0; p < object.size(); ++p) {
      const bool changed = !std::equal(&a.pixels[3 * p], &a.pixels[3 * p] + 3, &b.pixels[3 * p]);
      inside += object[p] != 0;
      (object[p] ? changed_inside : changed_outside) += changed;
    }
    EXPECT_EQ(changed_outside, 0u) << name;
    EXPECT_GT(changed_inside, inside / 2) << name;
  }
  EXPECT_EQ(images, plain.images);
}

// Geodesic angle between two rotations (deg).
double angle_deg(const glm::dmat3& a, const glm::dmat3& b) {
  const glm::dmat3 d = glm::transpose(a) * b;
  return std::acos(std::clamp((d[0][0] + d[1][1] + d[2][2] - 1) / 2, -1.0, 1.0)) * 180 / std::numbers::pi;
}

// Per written instance, the angle to the nearest ground-truth rotation of its object in LM-O.
std::vector<double> nearest_source_angles(const std::vector<SynthAnnotation>& written) {
  const BopDataset lmo = BopDataset::open({.root = testing::lmo_dir()});
  std::vector<double> out;
  for (const SynthAnnotation& w : written) {
    double best = 180;
    for (const BopAnnotation* a : lmo.annotations())
      if (a->obj_id == w.obj_id) best = std::min(best, angle_deg(nearest_rotation(a->pose.R), w.pose.R));
    out.push_back(best);
  }
  return out;
}

// Rotations drawn from a dataset are its ground truth turned by N(0, 15 deg) about a random
// axis: each within a few standard deviations of a source rotation, on average nearer than one,
// few almost copies; uniform rotations are much farther from them.
TEST_F(SynthScenesTest, RotationsFollowTheSourceDataset) {
  POSEFREE_SKIP_WITHOUT_LMO();
  SynthConfig c = lmo_scenes("rotations");
  c.objects = {};  // all six
  c.per_image = 2;
  c.images = 24;
  c.width = 128;
  c.height = 96;
  c.K = linemod_camera(128, 96);
  c.min_distance_mm = 700;
  c.max_distance_mm = 1000;
  c.batch = 12;
  SynthConfig uniform = c;
  uniform.out = dir_ / "uniform";
  c.rotations = testing::lmo_dir();
  const std::vector<double> near = nearest_source_angles(write_synthetic_dataset(ctx(), c));
  const std::vector<double> far = nearest_source_angles(write_synthetic_dataset(ctx(), uniform));
  const auto mean = [](const std::vector<double>& v) {
    return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
  };
  // |N(0, 15)| has mean 12 deg; the nearest source rotation is at most that far.
  EXPECT_LT(*std::max_element(near.begin(), near.end()), 4 * c.rotation_spread_deg);
  EXPECT_LT(mean(near), c.rotation_spread_deg);
  const auto copies = std::count_if(near.begin(), near.end(), [](double a) { return a < 1; });
  EXPECT_LT(copies, std::ssize(near) / 4) << "rotations near copies of the dataset's";  // ~5% expected
  EXPECT_GT(mean(far), 2 * mean(near));
}

// A BOP camera.json sets the image size and the intrinsics.
TEST_F(SynthTest, CameraFileSetsSizeAndIntrinsics) {
  const fs::path camera = dir_ / "camera.json";
  std::ofstream(camera) << R"({"cx": 99.5, "cy": 70.25, "depth_scale": 1.0, "fx": 300.0,
                               "fy": 310.0, "height": 140, "width": 200})";
  SynthConfig c = small("out");
  c.images = 2;
  c.camera = camera;
  write_synthetic_dataset(ctx(), c);
  const BopDataset dataset = BopDataset::open({.root = c.out, .split = "train"});
  const BopImage& image = dataset.images().at(0);
  EXPECT_EQ(image.width, 200);
  EXPECT_EQ(image.height, 140);
  EXPECT_EQ(image.K.fx, 300.0);
  EXPECT_EQ(image.K.fy, 310.0);
  EXPECT_EQ(image.K.cx, 99.5);
  EXPECT_EQ(image.K.cy, 70.25);
  EXPECT_EQ(read_image(image.rgb, 3).width, 200);
}

// Photographs as backgrounds: outside every instance's silhouette each image shows one of the
// photographs, resized to the image and flipped or not; a folder stands for its images; a
// missing path or an empty folder is refused naming it.
TEST_F(SynthTest, PhotographsBecomeTheBackgrounds) {
  // Two photographs at half the image's size: a red one with a horizontal ramp in green (so a flip
  // shows), and a flat blue one; a folder holds them, with a file that is not an image.
  const fs::path photos = dir_ / "photos";
  fs::create_directories(photos);
  std::vector<uint8_t> ramp(80 * 60 * 3), flat(80 * 60 * 3);
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) {
      const size_t p = (size_t(y) * 80 + x) * 3;
      ramp[p] = 200, ramp[p + 1] = uint8_t(3 * x), ramp[p + 2] = 0;
      flat[p] = 0, flat[p + 1] = 0, flat[p + 2] = 180;
    }
  write_png(photos / "a.png", ramp, 80, 60, 3);
  write_png(photos / "b.png", flat, 80, 60, 3);
  std::ofstream(photos / "notes.txt") << "not an image";
  SynthConfig c = small("over_photos");
  c.images = 24;  // each kind below is then drawn at least once but for odds of about 1 in 1,000
  c.noise_amplitude = 0;
  c.backgrounds = {photos};
  write_synthetic_dataset(ctx(), c);
  const BopDataset dataset = BopDataset::open({.root = c.out, .split = "train"});
  std::set<std::string> kinds;
  for (const BopImage& image : dataset.images()) {
    const Image8 rgb = read_image(image.rgb, 3);
    const Image8 mask = read_image(image.annotations.at(0).mask, 1);
    // Away from the silhouette (2 px: the photo's bilinear ramp and the object's edge), the
    // background is the flat photo, or the ramp read left to right or right to left.
    int flat_px = 0, ramp_px = 0, flipped_px = 0, background = 0;
    for (int y = 0; y < 120; ++y)
      for (int x = 2; x < 158; ++x) {
        bool near = false;
        for (int dy = -2; dy <= 2 && !near; ++dy)
          for (int dx = -2; dx <= 2 && !near; ++dx) {
            const int yy = std::clamp(y + dy, 0, 119);
            near = mask.pixels[size_t(yy) * 160 + x + dx] != 0;
          }
        if (near) continue;
        ++background;
        const uint8_t* px = &rgb.pixels[(size_t(y) * 160 + x) * 3];
        // The photo's column under image column x (bilinear, pixel centres aligned): (x + 0.5) / 2 - 0.5.
        const auto green = [](int column) { return 3.0 * std::clamp((column + 0.5) / 2 - 0.5, 0.0, 79.0); };
        flat_px += px[0] == 0 && px[1] == 0 && px[2] == 180;
        ramp_px += px[0] == 200 && std::abs(px[1] - green(x)) <= 1 && px[2] == 0;
        flipped_px += px[0] == 200 && std::abs(px[1] - green(159 - x)) <= 1 && px[2] == 0;
      }
    ASSERT_GT(background, 0);
    const int best = std::max({flat_px, ramp_px, flipped_px});
    EXPECT_EQ(best, background) << "image " << image.im_id;
    kinds.insert(best == flat_px ? "flat" : best == ramp_px ? "ramp" : "flipped");
  }
  EXPECT_EQ(kinds.size(), 3u) << "24 images should show each photograph, and the ramp both ways";

  expect_refused({
      {"missing photograph", [](SynthConfig& c) { c.backgrounds = {"/no/photo.png"}; },
       "background image '/no/photo.png' not found"},
      {"not an image", [&](SynthConfig& c) { c.backgrounds = {photos / "notes.txt"}; }, "is not a PNG or JPEG file"},
      {"empty folder", [&](SynthConfig& c) { fs::create_directories(dir_ / "empty"); c.backgrounds = {dir_ / "empty"}; },
       "holds no PNG or JPEG image"},
  });
}

// Bad scene settings are refused with a message that names them, before anything is written.
TEST_F(SynthTest, BadSceneConfigIsRefusedBeforeWriting) {
  const fs::path no_info = dir_ / "no_info";
  fs::create_directories(no_info);
  fs::copy_file(kToy, no_info / "obj_000001.ply");
  const fs::path camera = dir_ / "camera.json";
  std::ofstream(camera) << R"({"width": 160, "height": 120, "fx": 200, "fy": 200, "cx": 80})";
  const std::string lmo_models = (testing::lmo_dir() / "models").string();
  expect_refused({
      {"no instances", [](SynthConfig& c) { c.per_image = 0; }, "per_image must be"},
      {"overlap", [](SynthConfig& c) { c.max_overlap = 1.5; }, "max_overlap"},
      {"spread", [](SynthConfig& c) { c.rotation_spread_deg = -1; }, "rotation_spread_deg"},
      {"occluders", [](SynthConfig& c) { c.occluders = -2; }, "occluders must be"},
      {"ids without models", [](SynthConfig& c) { c.objects = {1}; }, "give the models folder"},
      {"missing models", [](SynthConfig& c) { c.models = "/no/such/models"; }, "not found"},
      {"models without info", [&](SynthConfig& c) { c.models = no_info; }, "has no models_info.json"},
      {"twice", [](SynthConfig& c) { c.meshes = {{kToy, 2}, {kToy, 2}}; }, "object 2 is listed twice"},
      {"bad id", [](SynthConfig& c) { c.meshes = {{kToy, 2}, {kToy, 0}}; }, "obj_id must be"},
      {"missing camera", [](SynthConfig& c) { c.camera = "/no/camera.json"; }, "camera file '/no/camera.json' not found"},
      {"camera without cy", [&](SynthConfig& c) { c.camera = camera; }, "no number \"cy\""},
      {"models and meshes", [&](SynthConfig& c) { c.models = lmo_models; c.meshes = {{kToy, 2}}; },
       "not both", true},
      {"unknown object", [&](SynthConfig& c) { c.models = lmo_models; c.objects = {1, 3}; },
       "object 3 is not in", true},
      {"object without rotations", [](SynthConfig& c) { c.obj_id = 2; c.rotations = testing::lmo_dir(); },
       "no ground truth of object 2", true},
      {"missing rotations split", [](SynthConfig& c) { c.rotations = testing::lmo_dir(); c.rotations_split = "val"; },
       "rotations dataset", true},
  });

  // Instances that cannot be placed without overlapping too much (five boxes over 90 px across
  // whose centres are in a 160x120 image): a runtime error that says so.
  SynthConfig crowded = small("out");
  for (int id = 1; id <= 5; ++id) crowded.meshes.push_back({kToy, id});
  crowded.per_image = 5;
  crowded.max_overlap = 0;
  crowded.min_distance_mm = crowded.max_distance_mm = 100;
  crowded.centre_margin = 0;
  try {
    write_synthetic_dataset(ctx(), crowded);
    ADD_FAILURE() << "crowded scene: no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("max_overlap"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(crowded.out));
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
