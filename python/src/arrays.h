// numpy <-> posefree conversions shared by the bindings: shapes checked with ValueErrors that name
// the argument, poses in BOP's convention (R row-major 3x3, t in mm).
#pragma once

#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "engine/geometry.h"

namespace posefree::python {

namespace py = pybind11;
using Doubles = py::array_t<double, py::array::c_style | py::array::forcecast>;

// [n] array whose element i is value(i).
template <typename F>
auto column(size_t n, F&& value) {
  using T = decltype(value(size_t(0)));
  auto a = py::array_t<T>(py::ssize_t(n));
  T* p = a.mutable_data();
  for (size_t i = 0; i < n; ++i) p[i] = value(i);
  return a;
}

// Throws ValueError unless `a` has exactly `shape` (-1: any length).
inline void check_shape(const py::array& a, std::initializer_list<py::ssize_t> shape, const char* name) {
  bool ok = a.ndim() == py::ssize_t(shape.size());
  for (size_t d = 0; ok && d < shape.size(); ++d) ok = shape.begin()[d] < 0 || a.shape(d) == shape.begin()[d];
  if (ok) return;
  std::vector<std::string> want, got;
  for (auto s : shape) want.push_back(s < 0 ? "N" : std::to_string(s));
  for (py::ssize_t d = 0; d < a.ndim(); ++d) got.push_back(std::to_string(a.shape(d)));
  throw py::value_error(fmt::format("{} must have shape [{}], not [{}]", name, fmt::join(want, ", "), fmt::join(got, ", ")));
}

// R [N, 3, 3] (or [3, 3]) and t [N, 3] (or [3]) as poses; ValueError for shapes or an invalid pose
// (non-finite, R not a rotation within kRotationTolerance), naming it.
inline std::vector<Pose> poses_from(const Doubles& R, const Doubles& t) {
  const bool single = R.ndim() == 2;
  check_shape(R, single ? std::initializer_list<py::ssize_t>{3, 3} : std::initializer_list<py::ssize_t>{-1, 3, 3}, "R");
  const py::ssize_t n = single ? 1 : R.shape(0);
  check_shape(t, single ? std::initializer_list<py::ssize_t>{3} : std::initializer_list<py::ssize_t>{n, 3}, "t");
  std::vector<Pose> poses(static_cast<size_t>(n));
  const double* r = R.data();
  const double* x = t.data();
  for (py::ssize_t i = 0; i < n; ++i) {
    std::array<double, 9> rows;
    std::copy(r + 9 * i, r + 9 * i + 9, rows.begin());
    poses[size_t(i)] = pose_from_bop(rows, {x[3 * i], x[3 * i + 1], x[3 * i + 2]});
    if (!is_valid_pose(poses[size_t(i)]))
      throw py::value_error(fmt::format("pose {} is not a finite rigid transform (R must be a rotation, "
                                        "t finite, in mm)", i));
  }
  return poses;
}

// A target given as a pose, the tuple (R [3, 3], t [3]); nullopt for anything else (a mask).
// ValueError, naming `what`, for a tuple of another length or an invalid pose.
inline std::optional<Pose> target_pose(const py::object& target, const std::string& what) {
  if (!py::isinstance<py::tuple>(target)) return std::nullopt;  // a list is a mask, as numpy would take it
  const auto pair = target.cast<py::tuple>();
  if (pair.size() != 2) throw py::value_error(what + ": a target pose is a pair (R [3, 3], t [3])");
  return poses_from(pair[0].cast<Doubles>(), pair[1].cast<Doubles>())[0];
}

// 9 numbers of a row-major OpenCV K as intrinsics; ValueError unless finite with positive focal lengths.
inline Intrinsics intrinsics_from(const double* K) {
  std::array<double, 9> rows;
  std::copy(K, K + 9, rows.begin());
  for (double v : rows)
    if (!std::isfinite(v)) throw py::value_error("K must be finite");
  if (!(rows[0] > 0 && rows[4] > 0)) throw py::value_error("K's focal lengths (K[0,0], K[1,1]) must be positive");
  return intrinsics_from_K(rows);
}

// K [3, 3] as intrinsics.
inline Intrinsics intrinsics_from(const Doubles& K) {
  check_shape(K, {3, 3}, "K");
  return intrinsics_from(K.data());
}

inline py::array_t<double> to_array(const Intrinsics& K) {
  py::array_t<double> a({3, 3});
  auto m = a.mutable_unchecked<2>();
  const double v[9] = {K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1};
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = v[i];
  return a;
}

// Poses as (R [N, 3, 3] row-major, t [N, 3] mm).
inline py::tuple to_arrays(const std::vector<Pose>& poses) {
  const py::ssize_t n = py::ssize_t(poses.size());
  py::array_t<double> R({n, py::ssize_t(3), py::ssize_t(3)}), t({n, py::ssize_t(3)});
  double* r = R.mutable_data();
  double* x = t.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto rows = rotation_to_bop(poses[size_t(i)].R);
    std::copy(rows.begin(), rows.end(), r + 9 * i);
    for (int k = 0; k < 3; ++k) x[3 * i + k] = poses[size_t(i)].t[k];
  }
  return py::make_tuple(R, t);
}

}  // namespace posefree::python
