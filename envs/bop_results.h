// BOP challenge results files: the pose estimates an evaluation reads and writes.
//
// A results file is CSV with the header `scene_id,im_id,obj_id,score,R,t,time`, one estimate a
// line: R is 9 numbers (row-major), t is 3 numbers in mm, each space-separated inside its field;
// time is seconds per image, -1 if unknown. Example:
//   2,3,1,0.95,0.8754 0.4787 -0.0686 0.3746 -0.7611 -0.5297 -0.3057 0.4380 -0.8455,161.69 -113.74 1112.83,0.12
#pragma once

#include "engine/geometry.h"

#include <filesystem>
#include <iosfwd>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace posefree {

// Thrown for a results file that is missing, malformed or holds an unusable estimate, and for
// results that cannot be written. The message starts with "SOURCE:LINE: " (reading) or
// "SOURCE: results[I]: " (writing, or results not read from a file) and names the problem.
struct BopResultsError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct BopResult {
  int scene_id = 0, im_id = 0, obj_id = 0;  // all >= 0
  double score = 0;
  Pose pose;          // object-to-camera, t in mm
  double time_s = -1;  // seconds for the whole image; -1 if unknown
  int line = 0;        // 1-based line of the file it was read from; 0 when not read from a file
};

// Largest deviation of R^T R from I (and of det R from 1) that results are used with as given,
// and that writing requires. Files written by other tools round R to a few digits: 4 decimals
// (error <= 5e-5 an entry) move R^T R by up to ~3e-4, well inside 1e-3. Reading accepts up to the
// dataset tolerance (kRotationTolerance, engine/geometry.h: BOP's ground truth is off by up to
// 0.014) and replaces a rotation beyond 1e-3 by its nearest rotation, with a warning; scaled,
// sheared, reflected or garbled matrices still fail.
inline constexpr double kBopRotationTolerance = 1e-3;

// Reads a results file. The header must be the first non-empty line; blank lines, CRLF line
// endings, a UTF-8 byte-order mark and whitespace around lines, fields and numbers are accepted;
// numbers may take any decimal or exponent form ("1", "+0.5", "-1.2e-3"). Ids must be
// non-negative integers, every number finite and R a rotation within kRotationTolerance; rows
// beyond kBopRotationTolerance are projected to the nearest rotation, and one warning (spdlog)
// says how many and by how much. Throws BopResultsError on the first problem. Several estimates
// of one instance are all returned; starts_from_results (envs/episode_source.h) with
// Estimates::top_by_score keeps the ones BOP's evaluation counts.
std::vector<BopResult> read_bop_results(const std::filesystem::path& path);

// Same, from a stream; `source` names it in messages (as the path does above).
std::vector<BopResult> read_bop_results(std::istream& in, const std::string& source);

// Writes a results file (LF line endings) with the shortest numbers that read back exactly.
// Atomic: writes PATH.tmp and renames it over PATH, so a process killed mid-write leaves either
// the old file or the new one, never half a file (there is no fsync: a power cut may still lose
// the new one). The folder must exist (it is not created). Results that read_bop_results would
// reject throw before anything is written; any other failure throws too, removes PATH.tmp and
// leaves an existing PATH untouched.
void write_bop_results(const std::filesystem::path& path, std::span<const BopResult> results);

// Same, to a stream; `source` names it in messages. Validates all results before writing any.
void write_bop_results(std::ostream& out, std::span<const BopResult> results,
                       const std::string& source);

// Whether a result is a missed detection as some methods write one: identity rotation and t = 0.
// It stands for no estimate: refining starts nowhere from it, and BOP's evaluation scores it as a
// wrong estimate.
bool is_missed_detection(const BopResult& result);

}  // namespace posefree
