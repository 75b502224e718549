// Checked access to the JSON files of a BOP dataset (envs/bop_json.h): reading and parsing a
// file, and the typed fields, id-keyed objects and error messages the BOP readers share.
#include "envs/bop_json.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <system_error>

namespace posefree::bop_json {

namespace fs = std::filesystem;

void Where::fail(const std::string& problem) const {
  std::string context;
  const auto add = [&](const char* what, int id) {
    if (id >= 0) context += fmt::format("{}{} {}", context.empty() ? "" : ", ", what, id);
  };
  add("scene", scene_id);
  add("image", im_id);
  add("annotation", gt_index);
  add("object", obj_id);
  throw BopError(file->string() + ": " + (context.empty() ? "" : context + ": ") + problem);
}

json read_json(const fs::path& path, const std::string& why_needed) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw BopError(path.string() + (fs::exists(path) ? " cannot be read: " : " not found: ") +
                   why_needed);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers beyond double
    throw BopError(path.string() + " is not valid JSON (" + e.what() +
                   "): repair or replace the file");
  }
}

std::string describe(const json& j) {
  return j.is_array() ? fmt::format("an array of {}", j.size()) : std::string(j.type_name());
}

const json& field(const json& j, const char* key, const Where& where) {
  if (!j.is_object())
    where.fail(fmt::format("expected a JSON object with \"{}\", got {}", key, describe(j)));
  const auto it = j.find(key);
  if (it == j.end()) where.fail(fmt::format("has no \"{}\"", key));
  return *it;
}

double number(const json& j, const char* key, const Where& where) {
  const json& value = field(j, key, where);
  if (!value.is_number())
    where.fail(fmt::format("\"{}\" must be a number, got {}", key, describe(value)));
  return value.get<double>();
}

int integer(const json& j, const char* key, const Where& where) {
  const json& value = field(j, key, where);
  if (!value.is_number_integer() || value.get<int64_t>() < 0 || value.get<int64_t>() > INT32_MAX)
    where.fail(fmt::format("\"{}\" must be a non-negative integer, got {}", key, value.dump()));
  return value.get<int>();
}

BoundingBox bbox(const json& j, const char* key, const Where& where) {
  const auto b = numbers<4>(j, key, where);
  return {int(std::lround(b[0])), int(std::lround(b[1])), int(std::lround(b[2])),
          int(std::lround(b[3]))};
}

int parse_id(const std::string& key, const Where& where) {
  int id = -1;
  const auto [end, error] = std::from_chars(key.data(), key.data() + key.size(), id);
  if (error != std::errc() || end != key.data() + key.size() || id < 0)
    where.fail(fmt::format("key \"{}\" is not a non-negative integer id", key));
  return id;
}

std::map<int, const json*> entries_by_id(const json& j, const Where& where) {
  if (!j.is_object()) where.fail("expected a JSON object keyed by id, got " + describe(j));
  std::map<int, const json*> out;
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!out.emplace(parse_id(it.key(), where), &*it).second)
      where.fail(fmt::format("id {} is listed twice", it.key()));
  return out;
}

}  // namespace posefree::bop_json
