#include "tools/poses_file.h"

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "engine/atomic_file.h"

namespace posefree {
namespace {

using nlohmann::json;

template <size_t N>
std::array<double, N> numbers(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != N)
    throw PosesFileError(where + " must be an array of " + std::to_string(N) + " numbers");
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) {
    if (!j[i].is_number())
      throw PosesFileError(where + "[" + std::to_string(i) + "] is not a number");
    out[i] = j[i].get<double>();
    if (!std::isfinite(out[i]))
      throw PosesFileError(where + "[" + std::to_string(i) + "] is not finite");
  }
  return out;
}

const json& field(const json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key))
    throw PosesFileError(where + " has no \"" + key + "\"");
  return j.at(key);
}

Pose read_pose(const json& j, const std::string& where) {
  const Pose pose = pose_from_bop(numbers<9>(field(j, "cam_R_m2c", where), where + ".cam_R_m2c"),
                                  numbers<3>(field(j, "cam_t_m2c", where), where + ".cam_t_m2c"));
  if (!is_valid_pose(pose))
    throw PosesFileError(where + ".cam_R_m2c is not a rotation matrix (orthonormal, det +1)");
  return pose;
}

json write_pose(const Pose& pose) {
  return {{"cam_R_m2c", rotation_to_bop(pose.R)},
          {"cam_t_m2c", std::array<double, 3>{pose.t.x, pose.t.y, pose.t.z}}};
}

}  // namespace

PosesFile read_poses_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw PosesFileError("poses file not found or unreadable: " + path.string());
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw PosesFileError("poses file " + path.string() + " is not valid JSON: " + e.what());
  }
  const std::string file = path.string();
  try {
    PosesFile out;
    const auto K = numbers<9>(field(j, "cam_K", file), "cam_K");
    // A pinhole without skew: [fx 0 cx; 0 fy cy; 0 0 1].
    if (K[1] != 0 || K[3] != 0 || K[6] != 0 || K[7] != 0 || K[8] != 1)
      throw PosesFileError("cam_K must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew)");
    out.K = intrinsics_from_K(K);
    if (!(out.K.fx > 0 && out.K.fy > 0)) throw PosesFileError("cam_K must have positive fx, fy");
    const json& w = field(j, "width", file);
    const json& h = field(j, "height", file);
    if (!w.is_number_integer() || !h.is_number_integer() || w.get<int64_t>() <= 0 ||
        h.get<int64_t>() <= 0 || w.get<int64_t>() > 16384 || h.get<int64_t>() > 16384)
      throw PosesFileError("width and height must be integers in 1..16384");
    out.width = w.get<int>();
    out.height = h.get<int>();
    if (j.contains("target") && !j["target"].is_null()) out.target = read_pose(j["target"], "target");
    const json& list = field(j, "hypotheses", file);
    if (!list.is_array() || list.empty())
      throw PosesFileError("\"hypotheses\" must be a non-empty array of poses");
    for (size_t i = 0; i < list.size(); ++i)
      out.hypotheses.push_back(read_pose(list[i], "hypotheses[" + std::to_string(i) + "]"));
    return out;
  } catch (const PosesFileError& e) {
    throw PosesFileError(file + ": " + e.what());
  }
}

void write_poses_file(const std::filesystem::path& path, const PosesFile& poses) {
  json j;
  j["cam_K"] = std::array<double, 9>{poses.K.fx, 0, poses.K.cx, 0, poses.K.fy, poses.K.cy, 0, 0, 1};
  j["width"] = poses.width;
  j["height"] = poses.height;
  if (poses.target) j["target"] = write_pose(*poses.target);
  j["hypotheses"] = json::array();
  for (const Pose& p : poses.hypotheses) j["hypotheses"].push_back(write_pose(p));
  try {
    write_file_atomically(path, j.dump(1) + "\n");
  } catch (const AtomicWriteError& e) {
    throw PosesFileError(std::string("cannot write poses file: ") + e.what());
  }
}

}  // namespace posefree
