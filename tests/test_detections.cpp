// COCO RLE masks (envs/coco_rle.h) and BOP / COCO detections files (envs/detections.h): the
// encoding bit for bit as pycocotools writes it, round trips, and an error naming the problem
// (and the detection) for every malformed input.
#include "envs/coco_rle.h"
#include "envs/detections.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "tests/error_message.h"
#include "tests/scratch_dir.h"

#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace posefree {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::invalid_argument_message;

// Row-major bytes from rows of '.' (outside) and '#' (inside).
std::vector<uint8_t> mask_of(const std::vector<std::string>& rows) {
  std::vector<uint8_t> out;
  for (const std::string& row : rows)
    for (const char c : row) out.push_back(c == '#' ? 255 : 0);
  return out;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// --- RLE ---------------------------------------------------------------------------------------

// h = 3, w = 2; column-major bits [0, 1, 1, 1, 0, 0]: a 0-run of 1, a 1-run of 3, a 0-run of 2.
TEST(CocoRle, DecodesColumnMajorRuns) {
  const CocoRle rle{3, 2, {1, 3, 2}};
  EXPECT_EQ(decode_rle(rle), mask_of({".#", "#.", "#."}));
  EXPECT_EQ(decode_rle(CocoRle{3, 2, {6}}), mask_of({"..", "..", ".."}));
  EXPECT_EQ(decode_rle(CocoRle{3, 2, {0, 6}}), mask_of({"##", "##", "##"}));
  // Empty runs in the middle are allowed (pycocotools never writes them, but they decode).
  EXPECT_EQ(decode_rle(CocoRle{3, 2, {1, 0, 0, 3, 2}}), mask_of({".#", "#.", "#."}));
  // A wide mask: run indices go down each column, x * h + y.
  EXPECT_EQ(decode_rle(CocoRle{2, 4, {3, 2, 1, 2}}), mask_of({"..##", ".#.#"}));
}

TEST(CocoRle, EncodesAsPycocotools) {
  EXPECT_EQ(encode_rle(mask_of({".#", "#.", "#."}), 2, 3).counts, (std::vector<uint32_t>{1, 3, 2}));
  // pycocotools: encode(np.ones((2, 2))) is {"size": [2, 2], "counts": "04"}.
  const CocoRle ones = encode_rle(mask_of({"##", "##"}), 2, 2);
  EXPECT_EQ(ones.height, 2);
  EXPECT_EQ(ones.width, 2);
  EXPECT_EQ(ones.counts, (std::vector<uint32_t>{0, 4}));
  EXPECT_EQ(rle_to_string(ones), "04");
  EXPECT_EQ(encode_rle(mask_of({"...", "..."}), 3, 2).counts, (std::vector<uint32_t>{6}));
  // Any nonzero byte is inside; columns (1, 2) and (0, 0).
  const std::vector<uint8_t> ones_and_twos = {1, 0, 2, 0};
  EXPECT_EQ(encode_rle(ones_and_twos, 2, 2).counts, (std::vector<uint32_t>{0, 2, 2}));
}

TEST(CocoRle, RandomMasksRoundTrip) {
  std::mt19937 rng(7);
  const std::pair<int, int> sizes[] = {{7, 5}, {5, 7}, {1, 1}, {1, 9}, {13, 1}, {64, 48}, {31, 17}};
  int tested = 0;
  for (const auto& [width, height] : sizes)
    for (const double density : {0.0, 0.05, 0.5, 0.95, 1.0})
      for (int trial = 0; trial < 5; ++trial) {
        std::bernoulli_distribution inside(density);
        std::vector<uint8_t> mask(size_t(width) * height);
        for (uint8_t& m : mask) m = inside(rng) ? 255 : 0;
        if (trial == 1) mask[0] = 255;  // starts with a 1: the first 0-run is empty
        if (trial == 2) mask[0] = 0;
        const CocoRle rle = encode_rle(mask, width, height);
        SCOPED_TRACE(::testing::Message() << width << "x" << height << " density " << density << " trial " << trial);
        EXPECT_EQ(rle.width, width);
        EXPECT_EQ(rle.height, height);
        EXPECT_EQ(rle.counts.front() == 0, mask[0] != 0);
        for (size_t i = 1; i + 1 < rle.counts.size(); ++i) EXPECT_GT(rle.counts[i], 0u);  // runs are maximal
        EXPECT_EQ(decode_rle(rle), mask);
        const std::string text = rle_to_string(rle);
        for (const char c : text) EXPECT_TRUE(c >= '0' && c <= 'o') << int(c);
        EXPECT_EQ(rle_counts_from_string(text), rle.counts);
        ++tested;
      }
  EXPECT_EQ(tested, 7 * 5 * 5);
}

// Values worked by hand from maskApi.c's rleToString: 5 bits a character, low bits first, 0x20
// set while more follow, '0' + chunk; counts from index 3 on stored as counts[i] - counts[i - 2].
TEST(CocoRle, CompressedStringsMatchPycocotools) {
  const auto check = [](std::vector<uint32_t> counts, const std::string& text) {
    EXPECT_EQ(rle_to_string(CocoRle{1, 1, counts}), text);
    EXPECT_EQ(rle_counts_from_string(text), counts) << text;
  };
  check({1, 3, 2}, "132");  // the h = 3, w = 2 mask above: no differences yet
  check({}, "");
  check({0, 4}, "04");
  check({10}, ":");      // 10 < 16: one character
  check({20}, "d0");     // 20 = 0b10100: bit 4 set, so a second chunk says "positive"
  check({1000}, "Xo0");  // 1000 = 8 + 31 * 32
  // 5, 10, 20, then 3 - 10 = -7: 25 (0b11001) with bit 4 set ends a negative value in one chunk.
  check({5, 10, 20, 3}, "5:d0I");
  // The 2x2 box of a 3-wide, 4-high image (columns 1 and 2, rows 1 and 2): runs 5, 2, 2, 2, 1;
  // differences 2 - 2 = 0 and 1 - 2 = -1 ('0' + 31 = 'O').
  check({5, 2, 2, 2, 1}, "5220O");
  // Differences both ways across the whole 32-bit range.
  const std::vector<uint32_t> extremes = {0, 4294967295u, 4294967295u, 0, 7};
  EXPECT_EQ(rle_counts_from_string(rle_to_string(CocoRle{1, 1, extremes})), extremes);
}

TEST(CocoRle, RejectsMalformedStrings) {
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("13 2"); }), "position 2"));
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("13p"); }), "'p' (code 112)"));
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("/"); }), "code 47"));
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string(std::string("1\x80", 2)); }), "code 128"));
  // 'X' has 0x20 set: another character must follow.
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("12X"); }), "cut short"));
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("12X"); }), "count 2"));
  // 'O' is -1: negative as a first count, and as 0 + (-1) from index 3 on.
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("O"); }), "comes out as -1"));
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("000O"); }), "count 3"));
  // 2^32 does not fit a count: six empty chunks that continue ('P'), then 4 << 30.
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string("PPPPPP4"); }), "4294967296"));
  EXPECT_TRUE(contains(invalid_argument_message([] { rle_counts_from_string(std::string(13, 'o') + "0"); }),
                       "longer than"));
}

TEST(CocoRle, RejectsCountsThatDoNotFitTheSize) {
  EXPECT_TRUE(contains(invalid_argument_message([] { decode_rle(CocoRle{3, 2, {1, 3}}); }), "add up to 4"));
  EXPECT_TRUE(contains(invalid_argument_message([] { decode_rle(CocoRle{3, 2, {1, 3, 3}}); }), "has 6"));
  EXPECT_TRUE(contains(invalid_argument_message([] { decode_rle(CocoRle{0, 2, {}}); }), "not positive"));
  EXPECT_TRUE(contains(invalid_argument_message([] { decode_rle(CocoRle{2, -1, {}}); }), "not positive"));
  // Counts whose 32-bit sum would wrap around to the size.
  EXPECT_TRUE(contains(invalid_argument_message([] { decode_rle(CocoRle{1, 2, {4294967295u, 3}}); }), "4294967298"));
  const std::vector<uint8_t> six(6, 0);
  EXPECT_TRUE(contains(invalid_argument_message([&] { encode_rle(six, 2, 2); }), "needs 4 bytes, got 6"));
  EXPECT_TRUE(contains(invalid_argument_message([&] { encode_rle({}, 0, 0); }), "not positive"));
}

TEST(CocoRle, ReadsBothJsonForms) {
  const CocoRle compressed = rle_from_json(json::parse(R"({"size": [4, 3], "counts": "5220O"})"));
  EXPECT_EQ(compressed.height, 4);
  EXPECT_EQ(compressed.width, 3);
  EXPECT_EQ(compressed.counts, (std::vector<uint32_t>{5, 2, 2, 2, 1}));
  const CocoRle plain = rle_from_json(json::parse(R"({"counts": [5, 2, 2, 2, 1], "size": [4, 3]})"));
  EXPECT_EQ(plain.counts, compressed.counts);
  EXPECT_EQ(decode_rle(plain), mask_of({"...", ".##", ".##", "..."}));
}

TEST(CocoRle, JsonErrorsNameTheProblem) {
  const auto message = [](const std::string& text) {
    return invalid_argument_message([&] { rle_from_json(json::parse(text)); });
  };
  EXPECT_TRUE(contains(message(R"({"counts": "04"})"), "no \"size\""));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2]})"), "no \"counts\""));
  EXPECT_TRUE(contains(message(R"({"size": [2], "counts": "04"})"), "[height, width]"));
  EXPECT_TRUE(contains(message(R"({"size": "2x2", "counts": "04"})"), "[height, width]"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 0], "counts": []})"), "\"size\"[1] must be a positive integer, got 0"));
  EXPECT_TRUE(contains(message(R"({"size": [2.5, 2], "counts": "04"})"), "\"size\"[0]"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2], "counts": 4})"), "string (compressed RLE) or a list"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2], "counts": [0, -4]})"), "\"counts\"[1]"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2], "counts": [0, 4.0]})"), "\"counts\"[1]"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2], "counts": [0, 4294967296]})"), "\"counts\"[1]"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2], "counts": [0, 3]})"), "add up to 3"));
  EXPECT_TRUE(contains(message(R"({"size": [2, 2], "counts": "0X"})"), "\"counts\": COCO RLE text ends"));
  EXPECT_TRUE(contains(message(R"([[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]])"), "polygon"));
  EXPECT_TRUE(contains(message("7"), "got number"));
}

// --- detections files --------------------------------------------------------------------------

// The shape of a BOP 2022-2024 default detections file (CNOS / Mask R-CNN, COCO results format):
// the first with a compressed mask, the second uncompressed, the third box-only. The images are
// 3 wide and 4 high, so that the masks can be checked pixel by pixel.
constexpr const char* kDetectionsFile = R"([
  {"scene_id": 48, "image_id": 1, "category_id": 5, "score": 0.974,
   "bbox": [1.0, 1.0, 2.0, 2.0], "time": 0.183,
   "segmentation": {"counts": "5220O", "size": [4, 3]}},
  {"scene_id": 48, "image_id": 1, "category_id": 12, "score": 0.51,
   "bbox": [0.6, 1.0, 2.2, 1.5], "time": 0.183,
   "segmentation": {"size": [4, 3], "counts": [1, 3, 8]}},
  {"scene_id": 49, "image_id": 7, "category_id": 5, "score": 0.2, "bbox": [-0.5, 2.25, 10, 4],
   "segmentation": null, "extra": "ignored"}
])";

class DetectionsTest : public ::testing::Test {
 protected:
  testing::ScratchDir scratch_{"posefree_detections"};

  fs::path write(const std::string& text, const std::string& name = "detections.json") {
    const fs::path path = scratch_.path() / name;
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }

  std::string error_of(const std::string& text) {
    const fs::path path = write(text);
    return testing::error_message<DetectionsError>([&] { read_detections(path); });
  }
};

TEST_F(DetectionsTest, ReadsTheCocoResultsFormat) {
  const std::vector<Detection> detections = read_detections(write(kDetectionsFile));
  ASSERT_EQ(detections.size(), 3u);

  const Detection& a = detections[0];
  EXPECT_EQ(a.scene_id, 48);
  EXPECT_EQ(a.im_id, 1);
  EXPECT_EQ(a.obj_id, 5);
  EXPECT_DOUBLE_EQ(a.score, 0.974);
  EXPECT_EQ(a.box, (BoundingBox{1, 1, 2, 2}));
  EXPECT_DOUBLE_EQ(a.time_s, 0.183);
  EXPECT_EQ(a.index, 0);
  ASSERT_TRUE(a.mask.has_value());
  EXPECT_EQ(detection_mask(a, 3, 4), mask_of({"...", ".##", ".##", "..."}));

  const Detection& b = detections[1];
  EXPECT_EQ(b.obj_id, 12);
  EXPECT_EQ(b.box, (BoundingBox{0, 1, 3, 2}));  // [0.6, 2.8) x [1, 2.5) rounded outward
  EXPECT_EQ(b.index, 1);
  EXPECT_EQ(detection_mask(b, 3, 4), mask_of({"...", "#..", "#..", "#.."}));

  const Detection& c = detections[2];
  EXPECT_EQ(c.scene_id, 49);
  EXPECT_EQ(c.im_id, 7);
  EXPECT_FALSE(c.mask.has_value());
  EXPECT_EQ(c.time_s, -1);
  EXPECT_EQ(c.box, (BoundingBox{-1, 2, 11, 5}));  // [-0.5, 9.5) x [2.25, 6.25)
  EXPECT_EQ(detection_mask(c, 3, 4), mask_of({"...", "...", "###", "###"}));  // the box, clipped
}

TEST_F(DetectionsTest, WrittenMasksReadBack) {
  std::mt19937 rng(3);
  std::bernoulli_distribution inside(0.3);
  std::vector<uint8_t> mask(size_t(17) * 11);
  for (uint8_t& m : mask) m = inside(rng) ? 255 : 0;
  const CocoRle rle = encode_rle(mask, 17, 11);
  json list = json::array();
  list.push_back({{"scene_id", 1}, {"image_id", 2}, {"category_id", 3}, {"score", 1},
                  {"bbox", {0, 0, 17, 11}}, {"segmentation", {{"size", {11, 17}}, {"counts", rle_to_string(rle)}}}});
  list.push_back({{"scene_id", 1}, {"image_id", 2}, {"category_id", 4}, {"score", 0}, {"bbox", {5, 5, 0, 0}},
                  {"segmentation", {{"size", {11, 17}}, {"counts", rle.counts}}}, {"time", -1}});
  const std::vector<Detection> detections = read_detections(write(list.dump()));
  ASSERT_EQ(detections.size(), 2u);
  EXPECT_EQ(detection_mask(detections[0], 17, 11), mask);
  EXPECT_EQ(detection_mask(detections[1], 17, 11), mask);
  EXPECT_EQ(detections[1].box, (BoundingBox{5, 5, 0, 0}));  // zero-size boxes are kept
  EXPECT_EQ(read_detections(write("[]")).size(), 0u);
}

TEST_F(DetectionsTest, MaskOfAnotherSizeNamesTheDetection) {
  const std::vector<Detection> detections = read_detections(write(kDetectionsFile));
  const std::string message = invalid_argument_message([&] { detection_mask(detections[1], 640, 480); });
  EXPECT_TRUE(contains(message, "detection 1 (scene 48, image 1, object 12)")) << message;
  EXPECT_TRUE(contains(message, "3 x 4")) << message;
  EXPECT_TRUE(contains(invalid_argument_message([&] { detection_mask(detections[2], 0, 4); }), "detection 2"));
}

TEST_F(DetectionsTest, FileErrors) {
  const fs::path missing = scratch_.path() / "none.json";
  const std::string not_found = testing::error_message<DetectionsError>([&] { read_detections(missing); });
  EXPECT_TRUE(not_found.starts_with(missing.string() + ": not found")) << not_found;
  EXPECT_TRUE(contains(error_of("[{\"scene_id\": 1,"), "not valid JSON"));
  EXPECT_TRUE(contains(error_of(R"([{"score": NaN}])"), "NaN or Infinity"));
  EXPECT_TRUE(contains(error_of(R"({"scene_id": 1})"), "expected a JSON list of detections, got object"));
}

// Every malformed entry is detection 1, after a good one: the message names the file, the index
// and the problem.
TEST_F(DetectionsTest, MalformedDetectionsNameTheirIndex) {
  const std::string good =
      R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4]})";
  const fs::path path = scratch_.path() / "detections.json";
  const auto check = [&](const std::string& bad, const std::string& reason) {
    const std::string message = error_of("[" + good + ", " + bad + "]");
    EXPECT_TRUE(message.starts_with(path.string() + ": detection 1: ")) << message;
    EXPECT_TRUE(contains(message, reason)) << message << "\n  expected: " << reason;
  };
  check(R"(7)", "expected a JSON object, got number");
  check(R"({"image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4]})", "no \"scene_id\"");
  check(R"({"scene_id": 1, "image_id": "2", "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4]})",
        "\"image_id\" must be a non-negative integer, got \"2\"");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": -3, "score": 0.5, "bbox": [1, 2, 3, 4]})",
        "\"category_id\" must be a non-negative integer, got -3");
  check(R"({"scene_id": 1.5, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4]})",
        "\"scene_id\"");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "bbox": [1, 2, 3, 4]})", "no \"score\"");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": "high", "bbox": [1, 2, 3, 4]})",
        "\"score\" must be a number, got string");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": -0.1, "bbox": [1, 2, 3, 4]})",
        "\"score\" -0.1 is negative");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5})", "no \"bbox\"");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3]})",
        "[x, y, width, height]");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, "3", 4]})",
        "\"bbox\"[2] must be a number");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, -4]})",
        "negative size");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1e12, 2, 3, 4]})",
        "reaches beyond");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4], "time": -2})",
        "\"time\" -2 is negative");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4], "time": "1s"})",
        "\"time\" must be a number");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4],
            "segmentation": {"size": [4, 3], "counts": [5, 2]}})",
        "segmentation: COCO RLE: 2 counts add up to 7 pixels");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4],
            "segmentation": {"size": [4, 3], "counts": "5 20O"}})",
        "position 1");
  check(R"({"scene_id": 1, "image_id": 2, "category_id": 3, "score": 0.5, "bbox": [1, 2, 3, 4],
            "segmentation": [[1, 1, 2, 1, 2, 2]]})",
        "polygon");
}

}  // namespace
}  // namespace posefree
