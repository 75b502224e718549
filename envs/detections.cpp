#include "envs/detections.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace posefree {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Box corners beyond this are no image's (and would overflow int once rounded).
constexpr double kMaxCoordinate = 1e8;

std::string describe(const json& j) {
  return j.is_array() ? fmt::format("an array of {}", j.size()) : std::string(j.type_name());
}

// One detection of a file, for messages.
struct Where {
  const fs::path& file;
  size_t index;

  [[noreturn]] void fail(const std::string& problem) const {
    throw DetectionsError(fmt::format("{}: detection {}: {}", file.string(), index, problem));
  }
};

const json& field(const json& entry, const char* key, const Where& where) {
  const auto it = entry.find(key);
  if (it == entry.end()) where.fail(fmt::format("has no \"{}\"", key));
  return *it;
}

// An optional field; null reads as absent (some exporters write "segmentation": null).
const json* optional_field(const json& entry, const char* key) {
  const auto it = entry.find(key);
  return it == entry.end() || it->is_null() ? nullptr : &*it;
}

int id(const json& entry, const char* key, const Where& where) {
  const json& v = field(entry, key, where);
  if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > std::numeric_limits<int>::max())
    where.fail(fmt::format("\"{}\" must be a non-negative integer, got {}", key, v.dump()));
  return v.get<int>();
}

// JSON holds no NaN or infinity and the parser rejects numbers beyond double, so every number
// read is finite; the check stays for what a caller may hand a json built in memory.
double number(const json& v, const std::string& name, const Where& where) {
  if (!v.is_number()) where.fail(fmt::format("{} must be a number, got {}", name, describe(v)));
  const double x = v.get<double>();
  if (!std::isfinite(x)) where.fail(fmt::format("{} is not finite", name));
  return x;
}

BoundingBox box(const json& entry, const Where& where) {
  const json& b = field(entry, "bbox", where);
  if (!b.is_array() || b.size() != 4)
    where.fail("\"bbox\" must be [x, y, width, height], got " + describe(b));
  double v[4];
  for (size_t i = 0; i < 4; ++i) v[i] = number(b[i], fmt::format("\"bbox\"[{}]", i), where);
  if (v[2] < 0 || v[3] < 0) where.fail(fmt::format("\"bbox\" has a negative size {} x {}", v[2], v[3]));
  // A corner may be a little outside the image (unclipped regression); far outside is garbage.
  for (const double corner : {v[0], v[1], v[0] + v[2], v[1] + v[3]})
    if (std::abs(corner) > kMaxCoordinate)
      where.fail(fmt::format("\"bbox\" [{}, {}, {}, {}] reaches beyond {} px", v[0], v[1], v[2], v[3], kMaxCoordinate));
  const int x0 = int(std::floor(v[0])), y0 = int(std::floor(v[1]));
  const int x1 = int(std::ceil(v[0] + v[2])), y1 = int(std::ceil(v[1] + v[3]));
  return {x0, y0, x1 - x0, y1 - y0};
}

Detection read_detection(const json& entry, const Where& where) {
  if (!entry.is_object()) where.fail("expected a JSON object, got " + describe(entry));
  Detection d;
  d.index = int(where.index);
  d.scene_id = id(entry, "scene_id", where);
  d.im_id = id(entry, "image_id", where);
  d.obj_id = id(entry, "category_id", where);
  d.score = number(field(entry, "score", where), "\"score\"", where);
  if (d.score < 0) where.fail(fmt::format("\"score\" {} is negative", d.score));
  d.box = box(entry, where);
  if (const json* time = optional_field(entry, "time")) {
    d.time_s = number(*time, "\"time\"", where);
    if (d.time_s < 0 && d.time_s != -1)
      where.fail(fmt::format("\"time\" {} is negative (-1 alone means unknown)", d.time_s));
  }
  if (const json* segmentation = optional_field(entry, "segmentation")) {
    try {
      d.mask = rle_from_json(*segmentation);
    } catch (const std::invalid_argument& e) {
      where.fail(e.what());
    }
  }
  return d;
}

}  // namespace

std::vector<Detection> read_detections(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw DetectionsError(fmt::format("{}: {}: a detections file is a JSON list of {{\"scene_id\", \"image_id\", "
                                      "\"category_id\", \"score\", \"bbox\", ...}}",
                                      path.string(), fs::exists(path) ? "cannot be read" : "not found"));
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  json list;
  try {
    list = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers beyond double
    // Python's json module writes NaN and Infinity, which are not JSON.
    const bool python_nan = text.find("NaN") != std::string::npos || text.find("Infinity") != std::string::npos;
    throw DetectionsError(fmt::format("{}: not valid JSON ({}){}", path.string(), e.what(),
                                      python_nan ? "; it holds NaN or Infinity, which JSON cannot" : ""));
  }
  if (!list.is_array())
    throw DetectionsError(
        fmt::format("{}: expected a JSON list of detections, got {}", path.string(), describe(list)));
  std::vector<Detection> out;
  out.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i) out.push_back(read_detection(list[i], Where{path, i}));
  return out;
}

std::vector<uint8_t> detection_mask(const Detection& d, int width, int height) {
  const auto name = [&] {
    return fmt::format("detection {} (scene {}, image {}, object {})", d.index, d.scene_id, d.im_id, d.obj_id);
  };
  if (width <= 0 || height <= 0)
    throw std::invalid_argument(fmt::format("{}: image size {} x {} is not positive", name(), width, height));
  if (d.mask) {
    if (d.mask->height != height || d.mask->width != width)
      throw std::invalid_argument(fmt::format("{}: its segmentation is {} x {} (width x height), its image {} x {}",
                                              name(), d.mask->width, d.mask->height, width, height));
    try {
      return decode_rle(*d.mask);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("{}: {}", name(), e.what()));
    }
  }
  std::vector<uint8_t> mask(size_t(width) * size_t(height), 0);
  const int x0 = std::clamp(d.box.x, 0, width), x1 = std::clamp(d.box.x + d.box.width, 0, width);
  const int y0 = std::clamp(d.box.y, 0, height), y1 = std::clamp(d.box.y + d.box.height, 0, height);
  for (int y = y0; y < y1; ++y)
    std::fill(mask.begin() + ptrdiff_t(y) * width + x0, mask.begin() + ptrdiff_t(y) * width + x1, uint8_t(255));
  return mask;
}

}  // namespace posefree
