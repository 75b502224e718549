#include "envs/bop_results.h"

#include "engine/atomic_file.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <ostream>
#include <sstream>
#include <string_view>
#include <system_error>
#include <type_traits>

#include <spdlog/spdlog.h>

namespace posefree {
namespace {

namespace fs = std::filesystem;

constexpr std::array<std::string_view, 7> kColumns = {"scene_id", "im_id", "obj_id", "score",
                                                      "R",        "t",     "time"};
constexpr std::string_view kHeader = "scene_id,im_id,obj_id,score,R,t,time";

// Whitespace that writers leave around lines and fields, including the CR of CRLF endings.
constexpr std::string_view kSpace = " \t\r\n\v\f";

// Spreadsheet programs start UTF-8 CSV files with a byte-order mark.
constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";

std::string_view trim(std::string_view s) {
  const size_t begin = s.find_first_not_of(kSpace);
  if (begin == std::string_view::npos) return {};
  return s.substr(begin, s.find_last_not_of(kSpace) - begin + 1);
}

// Splits at every comma and trims each field. "a,,b" keeps its empty middle field, so that a
// stray comma shows up as a wrong field count rather than being skipped.
std::vector<std::string_view> split_fields(std::string_view s) {
  std::vector<std::string_view> fields;
  for (size_t begin = 0;;) {
    const size_t comma = s.find(',', begin);
    fields.push_back(trim(s.substr(begin, comma - begin)));
    if (comma == std::string_view::npos) return fields;
    begin = comma + 1;
  }
}

// Splits at runs of whitespace, as BOP separates the numbers inside the R and t fields.
std::vector<std::string_view> split_words(std::string_view s) {
  std::vector<std::string_view> words;
  for (size_t begin = s.find_first_not_of(kSpace); begin != std::string_view::npos;) {
    const size_t end = s.find_first_of(kSpace, begin);
    words.push_back(s.substr(begin, end - begin));
    begin = s.find_first_not_of(kSpace, end);
  }
  return words;
}

// Shortest text that std::from_chars reads back as exactly `value`, independent of the locale
// (printf would write "0,5" under a German one).
std::string format_number(double value) {
  std::array<char, 32> buffer;
  const auto [end, ec] = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  return std::string(buffer.data(), end);
}

// Where a problem in the input is: messages read "SOURCE:LINE: reason".
struct Where {
  const std::string& source;
  int line;

  [[noreturn]] void fail(const std::string& reason) const {
    throw BopResultsError(source + ":" + std::to_string(line) + ": " + reason);
  }
};

// from_chars is locale-independent, unlike strtod, but rejects the leading '+' that some
// writers emit; drop it (leaving "+-1" to be rejected).
std::string_view without_plus(std::string_view s) {
  if (s.starts_with('+') && !s.substr(1).starts_with('-')) s.remove_prefix(1);
  return s;
}

// Parses all of `text` as a T. NaN and infinity parse here; why_unusable rejects them with the
// column that holds them.
template <typename T>
T parse_number(std::string_view text, const std::string& column, const Where& where) {
  if (text.empty()) where.fail(column + " is empty");
  const std::string_view digits = without_plus(text);
  T value{};
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  const std::string quoted = "'" + std::string(text) + "'";
  if (ec == std::errc::result_out_of_range) where.fail(column + ": " + quoted + " is out of range");
  if (ec != std::errc{} || end != digits.data() + digits.size())
    where.fail(column + ": " + quoted + " is not " + (std::is_integral_v<T> ? "an integer" : "a number"));
  return value;
}

// The N space-separated numbers of the R or t field.
template <size_t N>
std::array<double, N> parse_numbers(std::string_view field, const std::string& column,
                                    const Where& where) {
  const std::vector<std::string_view> words = split_words(field);
  if (words.size() != N)
    where.fail(column + ": found " + std::to_string(words.size()) + " numbers, " + std::to_string(N) +
               " expected");
  std::array<double, N> numbers;
  for (size_t i = 0; i < N; ++i) numbers[i] = parse_number<double>(words[i], column, where);
  return numbers;
}

// Why `r` is unusable with its rotation `tolerance`, or "" when it is usable. Reading (at the
// dataset's tolerance) and writing (at the results' tighter one) share this check, so whatever
// write_bop_results writes reads back unchanged.
std::string why_unusable(const BopResult& r, double tolerance) {
  const std::pair<const char*, int> ids[] = {{"scene_id", r.scene_id}, {"im_id", r.im_id}, {"obj_id", r.obj_id}};
  for (const auto& [column, id] : ids)
    if (id < 0) return std::string(column) + " is negative (" + std::to_string(id) + ")";
  if (!std::isfinite(r.score)) return "score is not finite (" + format_number(r.score) + ")";
  if (!std::isfinite(r.time_s)) return "time is not finite (" + format_number(r.time_s) + ")";
  // Entries are numbered in file order (row-major) so the message points at the right number.
  const std::array<double, 9> R = rotation_to_bop(r.pose.R);
  for (size_t i = 0; i < R.size(); ++i)
    if (!std::isfinite(R[i])) return "R[" + std::to_string(i) + "] is not finite (" + format_number(R[i]) + ")";
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(r.pose.t[i]))
      return "t[" + std::to_string(i) + "] is not finite (" + format_number(r.pose.t[i]) + ")";
  if (!is_valid_pose(r.pose, tolerance))
    return "R is not a rotation within " + format_number(tolerance) + " (largest entry of |R^T R - I| and |det R - 1|: " +
           format_number(rotation_deviation(r.pose.R)) + ")";
  return {};
}

void check_header(std::string_view line, const Where& where) {
  const std::vector<std::string_view> fields = split_fields(line);
  if (!std::equal(fields.begin(), fields.end(), kColumns.begin(), kColumns.end()))
    where.fail("expected the header '" + std::string(kHeader) + "', found '" + std::string(line) + "'");
}

BopResult parse_result(std::string_view line, const Where& where) {
  const std::vector<std::string_view> fields = split_fields(line);
  if (fields.size() != kColumns.size())
    where.fail("found " + std::to_string(fields.size()) + " fields, " + std::to_string(kColumns.size()) +
               " expected (" + std::string(kHeader) + ")");
  BopResult r;
  r.scene_id = parse_number<int>(fields[0], "scene_id", where);
  r.im_id = parse_number<int>(fields[1], "im_id", where);
  r.obj_id = parse_number<int>(fields[2], "obj_id", where);
  r.score = parse_number<double>(fields[3], "score", where);
  r.pose = pose_from_bop(parse_numbers<9>(fields[4], "R", where), parse_numbers<3>(fields[5], "t", where));
  r.time_s = parse_number<double>(fields[6], "time", where);
  r.line = where.line;
  if (const std::string why = why_unusable(r, kRotationTolerance); !why.empty()) where.fail(why);
  return r;
}

std::string format_result(const BopResult& r) {
  std::string s = std::to_string(r.scene_id) + ',' + std::to_string(r.im_id) + ',' +
                  std::to_string(r.obj_id) + ',' + format_number(r.score) + ',';
  const std::array<double, 9> R = rotation_to_bop(r.pose.R);
  for (size_t i = 0; i < R.size(); ++i) s += (i ? " " : "") + format_number(R[i]);
  s += ',';
  for (int i = 0; i < 3; ++i) s += (i ? " " : "") + format_number(r.pose.t[i]);
  return s + ',' + format_number(r.time_s);
}

// Rotations off by more than a writer's rounding (kBopRotationTolerance) but within the dataset
// tolerance, as BOP's own ground truth is, become their nearest rotation, with one warning for
// the file; rotations within rounding are used as given, so valid files read as they always did.
void project_loose_rotations(std::vector<BopResult>& results, const std::string& source) {
  int projected = 0;
  double largest = 0;
  for (BopResult& r : results) {
    const double deviation = rotation_deviation(r.pose.R);
    if (deviation <= kBopRotationTolerance) continue;
    r.pose.R = nearest_rotation(r.pose.R);
    ++projected;
    largest = std::max(largest, deviation);
  }
  if (projected > 0)
    spdlog::warn("{}: {} of {} rows have a rotation off orthonormal by more than {} (up to {:.4g}; at most {} is "
                 "accepted, as for ground truth): each is replaced by its nearest rotation",
                 source, projected, results.size(), kBopRotationTolerance, largest, kRotationTolerance);
}

}  // namespace

std::vector<BopResult> read_bop_results(std::istream& in, const std::string& source) {
  std::vector<BopResult> results;
  bool have_header = false;
  std::string text;
  for (int line = 1; std::getline(in, text); ++line) {
    if (line == 1 && text.starts_with(kUtf8Bom)) text.erase(0, kUtf8Bom.size());
    const std::string_view content = trim(text);
    if (content.empty()) continue;
    const Where where{source, line};
    if (have_header) {
      results.push_back(parse_result(content, where));
    } else {
      check_header(content, where);
      have_header = true;
    }
  }
  if (in.bad()) throw BopResultsError(source + ": read failed");
  if (!have_header) throw BopResultsError(source + ": empty, expected the header '" + std::string(kHeader) + "'");
  project_loose_rotations(results, source);
  return results;
}

std::vector<BopResult> read_bop_results(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BopResultsError(path.string() + ": cannot open: " + std::strerror(errno));
  return read_bop_results(in, path.string());
}

void write_bop_results(std::ostream& out, std::span<const BopResult> results, const std::string& source) {
  for (size_t i = 0; i < results.size(); ++i)
    if (const std::string why = why_unusable(results[i], kBopRotationTolerance); !why.empty())
      throw BopResultsError(source + ": results[" + std::to_string(i) + "]: " + why);
  out << kHeader << '\n';
  for (const BopResult& r : results) out << format_result(r) << '\n';
  if (!out) throw BopResultsError(source + ": write failed");
}

void write_bop_results(const fs::path& path, std::span<const BopResult> results) {
  const std::string source = path.string();
  // Formatting first validates every result before the disk is touched.
  std::ostringstream text;
  write_bop_results(text, results, source);
  const fs::path folder = path.parent_path();
  if (!folder.empty() && !fs::is_directory(folder))
    throw BopResultsError(source + ": '" + folder.string() + "' is not an existing folder");
  try {
    write_file_atomically(path, text.view());
  } catch (const AtomicWriteError& e) {
    throw BopResultsError(source + ": " + e.what());
  }
}

bool is_missed_detection(const BopResult& r) { return r.pose.t == glm::dvec3(0.0) && r.pose.R == glm::dmat3(1.0); }

}  // namespace posefree
