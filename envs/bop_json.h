// Checked access to the JSON files of a BOP dataset (internal to envs/bop_*.cpp): every failure
// throws BopError naming the file, the scene, image, annotation or object at fault and the problem.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <map>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "envs/bop_dataset.h"

namespace posefree::bop_json {

using nlohmann::json;

// Where a value comes from, for error messages. The text is built only when something fails,
// so that reading a large dataset pays nothing for it. -1 marks what does not apply.
struct Where {
  const std::filesystem::path* file = nullptr;
  int scene_id = -1, im_id = -1, gt_index = -1, obj_id = -1;

  [[noreturn]] void fail(const std::string& problem) const;
};

// The parsed file; BopError when it is missing, unreadable (`why_needed` says what it is for) or
// not JSON.
json read_json(const std::filesystem::path& path, const std::string& why_needed);

// What a JSON value is, for "expected X, got Y" messages.
std::string describe(const json& j);

const json& field(const json& j, const char* key, const Where& where);

// JSON cannot hold NaN or infinity and the parser rejects numbers beyond double's range, so
// every number read here is finite.
double number(const json& j, const char* key, const Where& where);

int integer(const json& j, const char* key, const Where& where);

// `list`, the value of `key` (or of its item `item` when item >= 0), as N numbers.
template <size_t N>
std::array<double, N> as_numbers(const json& list, const char* key, int item, const Where& where) {
  const auto name = [&] {
    return item < 0 ? fmt::format("\"{}\"", key) : fmt::format("\"{}\"[{}]", key, item);
  };
  if (!list.is_array() || list.size() != N)
    where.fail(fmt::format("{} must be an array of {} numbers, got {}", name(), N, describe(list)));
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) {
    if (!list[i].is_number()) where.fail(fmt::format("{}[{}] is not a number", name(), i));
    out[i] = list[i].get<double>();
  }
  return out;
}

template <size_t N>
std::array<double, N> numbers(const json& j, const char* key, const Where& where) {
  return as_numbers<N>(field(j, key, where), key, -1, where);
}

BoundingBox bbox(const json& j, const char* key, const Where& where);

// BOP keys objects and images by their decimal id, as JSON object keys.
int parse_id(const std::string& key, const Where& where);

// The entries of a JSON object keyed by id, in id order (JSON keys sort as text: "10" < "9").
std::map<int, const json*> entries_by_id(const json& j, const Where& where);

}  // namespace posefree::bop_json
