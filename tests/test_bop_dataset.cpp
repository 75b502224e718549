#include "envs/bop_dataset.h"
#include "envs/annotation_split.h"
#include "envs/bop_targets.h"

#include "engine/image_io.h"

#include <gtest/gtest.h>

#include "tests/lmo_data.h"
#include "tests/scratch_dir.h"
#include <nlohmann/json.hpp>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <set>
#include <tuple>
#include <string>
#include <unistd.h>

namespace posefree {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kLmo = testing::lmo_dir();
const fs::path kScene = kLmo / "test" / "000002";

json read_json_file(const fs::path& path) {
  std::ifstream in(path);
  return json::parse(in);
}

// Opened once: every LM-O test reads the same dataset with the default options.
const BopDataset& lmo() {
  static const BopDataset dataset = BopDataset::open({.root = kLmo});
  return dataset;
}

std::set<int> object_ids(const std::vector<const BopAnnotation*>& annotations) {
  std::set<int> ids;
  for (const BopAnnotation* a : annotations) ids.insert(a->obj_id);
  return ids;
}

// Annotations in scene_gt.json (and scene_gt_info.json) that satisfy `keep`, counted directly.
template <typename Keep>
size_t count_in_files(Keep keep) {
  const json gt = read_json_file(kScene / "scene_gt.json");
  const json info = read_json_file(kScene / "scene_gt_info.json");
  size_t count = 0;
  for (auto it = gt.begin(); it != gt.end(); ++it)
    for (size_t i = 0; i < it->size(); ++i)
      count += keep((*it)[i]["obj_id"].get<int>(), info[it.key()][i]["visib_fract"].get<double>());
  return count;
}

const std::set<int> kWithMesh = {1, 5, 6, 8, 9, 11};

TEST(BopDatasetLmo, OpensTheSceneWithItsImages) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset& d = lmo();
  ASSERT_EQ(d.images().size(), 130u);
  for (const BopImage& image : d.images()) {
    EXPECT_EQ(image.scene_id, 2);
    EXPECT_FALSE(image.annotations.empty());
    EXPECT_TRUE(fs::exists(image.rgb)) << image.rgb;
    EXPECT_EQ(image.rgb.extension(), ".png");
  }
  EXPECT_TRUE(
      std::is_sorted(d.images().begin(), d.images().end(),
                     [](const BopImage& a, const BopImage& b) { return a.im_id < b.im_id; }));
}

TEST(BopDatasetLmo, ObjectsAreThoseWithAMesh) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset& d = lmo();
  std::set<int> ids;
  for (const auto& [id, object] : d.objects()) {
    ids.insert(id);
    EXPECT_EQ(object.obj_id, id);
    EXPECT_TRUE(fs::exists(object.model)) << object.model;
    EXPECT_TRUE(fs::exists(object.model_eval)) << object.model_eval;
  }
  EXPECT_EQ(ids, kWithMesh);
  const BopObjectInfo& ape = d.objects().at(1);
  EXPECT_DOUBLE_EQ(ape.diameter_mm, 102.099);
  EXPECT_DOUBLE_EQ(ape.min.x, -37.9343);
  EXPECT_DOUBLE_EQ(ape.size.z, 91.769);
  EXPECT_EQ(ape.model.filename(), "obj_000001.ply");
}

TEST(BopDatasetLmo, SkipsObjectsWithoutAMeshWithOneNoticeEach) {
  POSEFREE_SKIP_WITHOUT_LMO();
  // Capture the log of a fresh open: one warning for object 10, one for 12.
  auto sink = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(100);
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  const BopDataset d = BopDataset::open({.root = kLmo});
  spdlog::set_default_logger(previous);

  const auto lines = sink->last_formatted();
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[0].find("object 10 has no mesh in models/: its 124 annotations"),
            std::string::npos)
      << lines[0];
  EXPECT_NE(lines[1].find("object 12 has no mesh in models/: its 130 annotations"),
            std::string::npos)
      << lines[1];

  EXPECT_EQ(object_ids(d.annotations()), kWithMesh);
  EXPECT_EQ(d.annotations().size(),
            count_in_files([](int obj, double) { return kWithMesh.contains(obj); }));
}

TEST(BopDatasetLmo, IntrinsicsAndSizeComeFromTheCamera) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const json camera = read_json_file(kLmo / "camera.json");
  for (const BopImage& image : lmo().images()) {
    EXPECT_DOUBLE_EQ(image.K.fx, 572.4114);
    EXPECT_DOUBLE_EQ(image.K.fy, 573.57043);
    EXPECT_DOUBLE_EQ(image.K.cx, 325.2611);
    EXPECT_DOUBLE_EQ(image.K.cy, 242.04899);
    EXPECT_DOUBLE_EQ(image.K.fx, camera["fx"].get<double>());
    EXPECT_DOUBLE_EQ(image.K.cy, camera["cy"].get<double>());
    EXPECT_EQ(image.width, 640);
    EXPECT_EQ(image.height, 480);
    EXPECT_DOUBLE_EQ(image.depth_scale, 1.0);
  }
}

TEST(BopDatasetLmo, FirstAnnotationMatchesTheFiles) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const json gt = read_json_file(kScene / "scene_gt.json");
  const json info = read_json_file(kScene / "scene_gt_info.json");
  int first_id = INT32_MAX;
  for (auto it = gt.begin(); it != gt.end(); ++it)
    first_id = std::min(first_id, std::stoi(it.key()));
  const json& expected = gt[std::to_string(first_id)][0];
  const json& expected_info = info[std::to_string(first_id)][0];

  const BopAnnotation& a = *lmo().annotations().front();
  EXPECT_EQ(a.scene_id, 2);
  EXPECT_EQ(a.im_id, first_id);
  EXPECT_EQ(a.gt_index, 0);
  EXPECT_EQ(a.obj_id, expected["obj_id"].get<int>());
  const auto R = expected["cam_R_m2c"].get<std::vector<double>>();
  const auto t = expected["cam_t_m2c"].get<std::vector<double>>();
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) EXPECT_DOUBLE_EQ(a.pose.R[col][row], R[row * 3 + col]);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(a.pose.t[i], t[i]);
  const auto box = expected_info["bbox_visib"].get<std::vector<int>>();
  EXPECT_EQ(a.bbox_visib, (BoundingBox{box[0], box[1], box[2], box[3]}));
  EXPECT_DOUBLE_EQ(a.visib_fract, expected_info["visib_fract"].get<double>());
  EXPECT_TRUE(a.mask.empty());  // the sample has no mask files
  EXPECT_TRUE(a.mask_visib.empty());
}

TEST(BopDatasetLmo, AnnotationsAreOrderedBySceneImageAndIndex) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const auto all = lmo().annotations();
  EXPECT_TRUE(
      std::is_sorted(all.begin(), all.end(), [](const BopAnnotation* a, const BopAnnotation* b) {
        return std::tie(a->scene_id, a->im_id, a->gt_index) <
               std::tie(b->scene_id, b->im_id, b->gt_index);
      }));
}

TEST(BopDatasetLmo, FiltersByVisibleFraction) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset d = BopDataset::open({.root = kLmo, .min_visib_fract = 0.8});
  const auto kept = d.annotations();
  EXPECT_LT(kept.size(), lmo().annotations().size());
  for (const BopAnnotation* a : kept) EXPECT_GE(a->visib_fract, 0.8);
  EXPECT_EQ(kept.size(), count_in_files([](int obj, double visib) {
              return kWithMesh.contains(obj) && visib >= 0.8;
            }));
  for (const BopImage& image : d.images()) EXPECT_FALSE(image.annotations.empty());
}

TEST(BopDatasetLmo, FiltersByObject) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset d = BopDataset::open({.root = kLmo, .objects = {9, 1}});
  EXPECT_EQ(object_ids(d.annotations()), (std::set<int>{1, 9}));
  EXPECT_EQ(d.objects().size(), 2u);
  EXPECT_EQ(d.annotations().size(),
            count_in_files([](int obj, double) { return obj == 1 || obj == 9; }));
}

TEST(BopDatasetLmo, AskingForAnObjectWithoutAMeshIsAnError) {
  POSEFREE_SKIP_WITHOUT_LMO();
  try {
    BopDataset::open({.root = kLmo, .objects = {10}});
    FAIL() << "no error";
  } catch (const BopError& e) {
    EXPECT_NE(std::string(e.what()).find("object 10"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("1, 5, 6, 8, 9, 11"), std::string::npos) << e.what();
  }
}

TEST(BopDatasetLmo, HashedSplitIsDeterministicDisjointByImageAndSized) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const auto all = lmo().annotations();
  const auto hashed = [](double test_fraction, uint64_t seed) {
    return SplitRule{.test_fraction = test_fraction, .holdout = Holdout::kHashed, .seed = seed};
  };
  const Split a = split_annotations(all, hashed(0.25, 7));
  const Split again = split_annotations(all, hashed(0.25, 7));
  const Split other = split_annotations(all, hashed(0.25, 8));
  EXPECT_EQ(a.train, again.train);
  EXPECT_EQ(a.test, again.test);
  EXPECT_NE(a.test, other.test);
  EXPECT_EQ(a.train.size() + a.test.size(), all.size());

  const auto images_of = [](const std::vector<const BopAnnotation*>& list) {
    std::set<std::pair<int, int>> images;
    for (const BopAnnotation* x : list) images.insert({x->scene_id, x->im_id});
    return images;
  };
  const auto train_images = images_of(a.train), test_images = images_of(a.test);
  for (const auto& image : test_images) EXPECT_FALSE(train_images.contains(image));
  EXPECT_EQ(test_images.size(), 33u);  // round(0.25 * 130) = 32.5 -> 33
  EXPECT_EQ(train_images.size(), 97u);

  // The result depends on the set of annotations, not their order.
  std::vector<const BopAnnotation*> reversed(all.rbegin(), all.rend());
  EXPECT_EQ(images_of(split_annotations(reversed, hashed(0.25, 7)).test), test_images);

  EXPECT_TRUE(split_annotations(all, hashed(0, 7)).test.empty());
  EXPECT_TRUE(split_annotations(all, hashed(1, 7)).train.empty());
  EXPECT_THROW(split_annotations(all, hashed(1.5, 7)), std::invalid_argument);
}

// Two scenes of 20 and 10 images, two objects in each image, given out of order: the block rule
// holds out each scene's last images by id, leaves the gap before them out, trains on the rest.
TEST(AnnotationSplit, BlockHoldsOutTheLastImagesOfEachSceneAfterAGap) {
  std::vector<BopAnnotation> store;
  for (int scene : {3, 1})
    for (int im = (scene == 1 ? 20 : 10); im >= 1; --im)
      for (int obj : {5, 8}) store.push_back({.scene_id = scene, .im_id = im * 7, .obj_id = obj});
  std::vector<const BopAnnotation*> all;
  for (const BopAnnotation& a : store) all.push_back(&a);

  const SplitRule rule{.test_fraction = 0.3, .holdout = Holdout::kBlock, .gap_fraction = 0.1};
  const Split split = split_annotations(all, rule);
  const auto ids = [](const std::vector<const BopAnnotation*>& list, int scene) {
    std::set<int> images;
    for (const BopAnnotation* a : list)
      if (a->scene_id == scene) images.insert(a->im_id / 7);
    return images;
  };
  // Scene 1: 20 images, 6 held out (15..20), 2 left out (13, 14). Scene 3: 10, 3 held out, 1 left out.
  EXPECT_EQ(ids(split.test, 1), (std::set<int>{15, 16, 17, 18, 19, 20}));
  EXPECT_EQ(ids(split.test, 3), (std::set<int>{8, 9, 10}));
  EXPECT_EQ(*ids(split.train, 1).rbegin(), 12);
  EXPECT_EQ(ids(split.train, 1).size(), 12u);
  EXPECT_EQ(*ids(split.train, 3).rbegin(), 6);
  EXPECT_EQ(split.train.size() + split.test.size(), all.size() - 2 * (2 + 1));
  // Each list keeps the input's order, and both objects of an image go the same way.
  EXPECT_TRUE(std::is_sorted(split.test.begin(), split.test.end()));
  EXPECT_EQ(split.test.size(), 2 * (6 + 3u));

  // No gap: every image is trained on or held out. The whole set held out: nothing to train on.
  EXPECT_EQ(split_annotations(all, {.test_fraction = 0.3, .gap_fraction = 0}).train.size(), 2 * (14 + 7u));
  EXPECT_TRUE(split_annotations(all, {.test_fraction = 1}).train.empty());
  EXPECT_THROW(split_annotations(all, {.gap_fraction = -0.1}), std::invalid_argument);
  EXPECT_EQ(parse_holdout("block"), Holdout::kBlock);
  EXPECT_EQ(to_string(parse_holdout("hashed")), "hashed");
  EXPECT_THROW(parse_holdout("random"), std::invalid_argument);
}

// A validation block sits before the held-out block's gap, with a gap of its own before it, so
// that no validation image neighbours a training or a held-out one.
TEST(AnnotationSplit, ValidationBlockLiesBetweenTwoGapsBeforeTheHeldOutBlock) {
  std::vector<BopAnnotation> store;
  for (int im = 20; im >= 1; --im) store.push_back({.scene_id = 1, .im_id = im, .obj_id = 5});
  std::vector<const BopAnnotation*> all;
  for (const BopAnnotation& a : store) all.push_back(&a);
  const auto ids = [](const std::vector<const BopAnnotation*>& list) {
    std::set<int> images;
    for (const BopAnnotation* a : list) images.insert(a->im_id);
    return images;
  };
  const SplitRule rule{.test_fraction = 0.3, .gap_fraction = 0.1, .validation_fraction = 0.15};
  const Split split = split_annotations(all, rule);
  // 20 images: 6 held out (15..20), 2 left out (13, 14), 3 for validation (10..12), 2 left out (8, 9).
  EXPECT_EQ(ids(split.test), (std::set<int>{15, 16, 17, 18, 19, 20}));
  EXPECT_EQ(ids(split.validation), (std::set<int>{10, 11, 12}));
  EXPECT_EQ(ids(split.train), (std::set<int>{1, 2, 3, 4, 5, 6, 7}));
  // Without a validation share the split is the one of before, with the list empty.
  const Split plain = split_annotations(all, {.test_fraction = 0.3, .gap_fraction = 0.1});
  EXPECT_TRUE(plain.validation.empty());
  EXPECT_EQ(ids(plain.train).size(), 12u);
  EXPECT_EQ(ids(plain.test), ids(split.test));
  // Hashed: the images ranked after the held-out ones, disjoint from both other lists.
  const Split hashed = split_annotations(
      all, {.test_fraction = 0.3, .holdout = Holdout::kHashed, .validation_fraction = 0.2, .seed = 3});
  EXPECT_EQ(hashed.test.size(), 6u);
  EXPECT_EQ(hashed.validation.size(), 4u);
  EXPECT_EQ(hashed.train.size(), 10u);
  for (int im : ids(hashed.validation)) {
    EXPECT_FALSE(ids(hashed.test).contains(im));
    EXPECT_FALSE(ids(hashed.train).contains(im));
  }
  EXPECT_THROW(split_annotations(all, {.validation_fraction = 1.5}), std::invalid_argument);
}

TEST(BopDatasetLmo, OpensQuickly) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const auto start = std::chrono::steady_clock::now();
  const BopDataset d = BopDataset::open({.root = kLmo});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("open() of the LM-O sample: %.1f ms\n", seconds * 1e3);
  EXPECT_EQ(d.images().size(), 130u);
  EXPECT_LT(seconds, 1.0);  // reads JSON and checks files; it decodes no image
}

// A one-scene, one-image dataset written from scratch, which each error test breaks in one way.
class BopDatasetErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    write("models/models_info.json",
          R"({"1": {"diameter": 100, "min_x": -1, "min_y": -2, "min_z": -3,)"
          R"( "size_x": 2, "size_y": 4, "size_z": 6}})");
    write("models/obj_000001.ply", "ply\n");  // only its existence matters to the reader
    write("test/000001/scene_gt.json", R"({"0": [)" + annotation(kIdentity) + "]}");
    write("test/000001/scene_camera.json",
          R"({"0": {"cam_K": [500, 0, 2, 0, 500, 1.5, 0, 0, 1], "depth_scale": 0.1}})");
    write("test/000001/scene_gt_info.json",
          R"({"0": [{"bbox_obj": [0, 0, 4, 3], "bbox_visib": [1, 1, 2, 2], "visib_fract": 0.5}]})");
    const std::vector<uint8_t> rgb(4 * 3 * 3, 128);  // 4x3, no camera.json: size from the header
    fs::create_directories(root_ / "test/000001/rgb");
    write_png(root_ / "test/000001/rgb/000000.png", rgb, 4, 3, 3);
  }

  static constexpr const char* kIdentity = "[1, 0, 0, 0, 1, 0, 0, 0, 1]";
  static std::string annotation(const std::string& R) {
    return R"({"cam_R_m2c": )" + R + R"(, "cam_t_m2c": [0, 0, 500], "obj_id": 1})";
  }

  void write(const std::string& relative, const std::string& text) const {
    fs::create_directories((root_ / relative).parent_path());
    std::ofstream(root_ / relative) << text;
  }

  // Opening fails with a BopError whose message contains each of `parts`.
  void expect_error(const std::vector<std::string>& parts, BopDatasetOptions options = {}) const {
    if (options.root.empty()) options.root = root_;
    try {
      BopDataset::open(options);
      ADD_FAILURE() << "no error";
    } catch (const BopError& e) {
      for (const std::string& part : parts)
        EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
            << "message lacks \"" << part << "\": " << e.what();
    }
  }

  testing::ScratchDir scratch_{"posefree_bop"};
  const fs::path root_ = scratch_.path();
};

TEST_F(BopDatasetErrors, TheIntactFakeDatasetOpens) {
  write("test/000001/mask_visib/000000_000000.png", "");  // the reader only checks it exists
  const BopDataset d = BopDataset::open({.root = root_});
  ASSERT_EQ(d.images().size(), 1u);
  const BopImage& image = d.images()[0];
  EXPECT_EQ(image.width, 4);
  EXPECT_EQ(image.height, 3);
  EXPECT_DOUBLE_EQ(image.depth_scale, 0.1);
  EXPECT_DOUBLE_EQ(image.K.cy, 1.5);
  ASSERT_EQ(image.annotations.size(), 1u);
  const BopAnnotation& a = image.annotations[0];
  EXPECT_EQ(a.scene_id, 1);
  EXPECT_EQ(a.bbox_visib, (BoundingBox{1, 1, 2, 2}));
  EXPECT_EQ(a.mask_visib, root_ / "test/000001/mask_visib/000000_000000.png");
  EXPECT_TRUE(a.mask.empty());
  EXPECT_TRUE(d.objects().at(1).model_eval.empty());
}

TEST_F(BopDatasetErrors, WithoutSceneGtInfoVisibilityIsUnknown) {
  fs::remove(root_ / "test/000001/scene_gt_info.json");
  EXPECT_DOUBLE_EQ(BopDataset::open({.root = root_}).annotations()[0]->visib_fract, -1);
  expect_error({"scene_gt_info.json not found", "min_visib_fract"}, {.min_visib_fract = 0.5});
}

TEST_F(BopDatasetErrors, MissingRoot) {
  expect_error({"posefree_no_such_dataset", "not found"},
               {.root = root_ / "posefree_no_such_dataset"});
}

TEST_F(BopDatasetErrors, MissingModelsInfo) {
  fs::remove(root_ / "models/models_info.json");
  expect_error({"models/models_info.json not found"});
}

TEST_F(BopDatasetErrors, SymmetriesAreReadAndMalformedOnesNamed) {
  const std::string object = R"({"1": {"diameter": 100, "min_x": -1, "min_y": -2, "min_z": -3,)"
                             R"( "size_x": 2, "size_y": 4, "size_z": 6,)";
  write("models/models_info.json",
        object + R"( "symmetries_discrete": [[-1, 0, 0, 4, 0, -1, 0, 5, 0, 0, 1, 6, 0, 0, 0, 1]],)"
                 R"( "symmetries_continuous": [{"axis": [0, 0, 2], "offset": [1, 2, 3]}]}})");
  const BopObjectInfo o = BopDataset::open({.root = root_}).objects().at(1);
  ASSERT_EQ(o.symmetries_discrete.size(), 1u);
  EXPECT_EQ(o.symmetries_discrete[0].R, glm::dmat3(-1, 0, 0, 0, -1, 0, 0, 0, 1));  // row-major 4x4
  EXPECT_EQ(o.symmetries_discrete[0].t, glm::dvec3(4, 5, 6));
  ASSERT_EQ(o.symmetries_continuous.size(), 1u);
  EXPECT_EQ(o.symmetries_continuous[0].axis, glm::dvec3(0, 0, 1));  // normalised
  EXPECT_EQ(o.symmetries_continuous[0].offset, glm::dvec3(1, 2, 3));
  write("models/models_info.json", object + R"( "symmetries_discrete": [[1, 0, 0]]}})");
  expect_error(
      {"models_info.json", "object 1", "\"symmetries_discrete\"[0] must be an array of 16 numbers"});
  write("models/models_info.json",
        object + R"( "symmetries_continuous": [{"axis": [0, 0, 0], "offset": [0, 0, 0]}]}})");
  expect_error({"object 1", "\"axis\" must not be zero"});
}

TEST_F(BopDatasetErrors, MissingSplit) {
  expect_error({"train_pbr not found"}, {.split = "train_pbr"});
}

TEST_F(BopDatasetErrors, MissingSceneGt) {
  // A split without any ground truth says what opens it (refine --init); one scene without it
  // among scenes with it names the file.
  fs::remove(root_ / "test/000001/scene_gt.json");
  expect_error({"test has no ground truth", "refine --init"});
  write("test/000002/scene_gt.json", R"({"0": [)" + annotation(kIdentity) + "]}");
  expect_error({"test/000001/scene_gt.json not found"});
}

TEST_F(BopDatasetErrors, MissingSceneCamera) {
  fs::remove(root_ / "test/000001/scene_camera.json");
  expect_error({"test/000001/scene_camera.json not found"});
}

TEST_F(BopDatasetErrors, MalformedSceneGt) {
  write("test/000001/scene_gt.json", R"({"0": [{"cam_R_m2c": [1, 0,)");
  expect_error({"test/000001/scene_gt.json is not valid JSON", "parse error"});
}

TEST_F(BopDatasetErrors, NumberBeyondDoubleIsMalformed) {
  write("test/000001/scene_gt.json",
        R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1],)"
        R"( "cam_t_m2c": [1e999, 0, 500], "obj_id": 1}]})");
  expect_error({"scene_gt.json is not valid JSON", "1e999"});
}

TEST_F(BopDatasetErrors, RotationWithWrongLength) {
  write("test/000001/scene_gt.json", R"({"0": [)" + annotation("[1, 0, 0, 0, 1, 0, 0, 0]") + "]}");
  expect_error({"scene_gt.json: scene 1, image 0, annotation 0", "cam_R_m2c", "9 numbers"});
}

TEST_F(BopDatasetErrors, RotationThatIsNotARotation) {
  write("test/000001/scene_gt.json", R"({"0": [)" + annotation(kIdentity) + ", " +
                                         annotation("[1, 0, 0, 0, 1, 0, 0, 0, -1]") + "]}");
  write("test/000001/scene_gt_info.json",
        R"({"0": [{"bbox_obj": [0, 0, 4, 3], "bbox_visib": [1, 1, 2, 2], "visib_fract": 0.5},)"
        R"( {"bbox_obj": [0, 0, 4, 3], "bbox_visib": [1, 1, 2, 2], "visib_fract": 0.5}]})");
  expect_error({"scene_gt.json: scene 1, image 0, annotation 1", "not a rotation matrix"});
}

TEST_F(BopDatasetErrors, ImageWithoutACamera) {
  write("test/000001/scene_camera.json", R"({"5": {"cam_K": [500, 0, 2, 0, 500, 1.5, 0, 0, 1]}})");
  expect_error({"scene_camera.json: scene 1, image 0", "no entry for this image"});
}

TEST_F(BopDatasetErrors, SceneGtInfoThatDoesNotMatchSceneGt) {
  write("test/000001/scene_gt_info.json", R"({"0": []})");
  expect_error({"scene_gt_info.json: scene 1, image 0", "one per scene_gt.json annotation"});
}

TEST_F(BopDatasetErrors, MissingRgbImage) {
  fs::remove(root_ / "test/000001/rgb/000000.png");
  expect_error({"test/000001/rgb/000000.png (or .jpg) not found", "scene 1 image 0"});
}

TEST_F(BopDatasetErrors, TestTargetsCountTheInstancesTheDatasetHolds) {
  // Two targets: this image's object 1 (inst_count 3, but the dataset holds one instance) and an
  // image the dataset lacks; and a malformed file.
  write("targets.json", R"([{"scene_id": 1, "im_id": 0, "obj_id": 1, "inst_count": 3},)"
                        R"( {"scene_id": 1, "im_id": 7, "obj_id": 1, "inst_count": 1}])");
  const BopDataset d = BopDataset::open({.root = root_});
  const TargetSet set = target_set(d, read_bop_targets(root_ / "targets.json"));
  EXPECT_EQ(set.keys, (std::set<std::tuple<int, int, int>>{{1, 0, 1}}));
  EXPECT_EQ(set.instances, (std::map<int, int>{{1, 1}}));
  std::vector<EpisodeStart> estimates{{d.annotations()[0], d.annotations()[0]->pose}};
  EXPECT_EQ(keep_targets(estimates, set), 0u);
  EXPECT_EQ(keep_targets(estimates, TargetSet{}), 1u);
  EXPECT_TRUE(estimates.empty());
  write("targets.json", R"([{"scene_id": 1, "im_id": -2, "obj_id": 1, "inst_count": 1}])");
  try {
    read_bop_targets(root_ / "targets.json");
    ADD_FAILURE() << "no error";
  } catch (const BopError& e) {
    EXPECT_NE(std::string(e.what()).find("target 0: \"im_id\" must be a non-negative integer"), std::string::npos)
        << e.what();
  }
}

TEST_F(BopDatasetErrors, MergeAddsAnotherDatasetsImagesAndRefusesSharedOnes) {
  POSEFREE_SKIP_WITHOUT_LMO();
  // Training on real frames and synthetic ones at once: LM-O's scene 2 plus this scene 1.
  BopDataset merged = BopDataset::open({.root = kLmo});
  const size_t images = merged.images().size(), annotations = merged.annotations().size();
  const BopDataset fake = BopDataset::open({.root = root_});
  merged.merge(fake);
  EXPECT_EQ(merged.images().size(), images + 1);
  EXPECT_EQ(merged.annotations().size(), annotations + 1);
  EXPECT_EQ(merged.annotations()[0]->scene_id, 1);  // still ordered by (scene, image)
  EXPECT_TRUE(merged.find_image(1, 0));
  EXPECT_EQ(merged.objects().at(1).diameter_mm, lmo().objects().at(1).diameter_mm);  // this dataset's model kept
  try {
    merged.merge(fake);
    ADD_FAILURE() << "no error";
  } catch (const BopError& e) {
    EXPECT_NE(std::string(e.what()).find("scene 1 image 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace posefree
