// BOP19's VSD (envs/vsd.h) against hand-computed cases on tiny depth images: a perfect estimate,
// one wrong only in depth, an occluded object, a missing test depth, an empty union.
#include "envs/vsd.h"

#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace posefree {
namespace {

constexpr int kW = 4, kH = 3;
// A long focal length: distances equal depths to 1e-6 over these pixels.
const Intrinsics kK{.fx = 1000, .fy = 1000, .cx = 1.5, .cy = 1};
constexpr double kDiameter = 100;

// A 4x3 depth image, `mm` at the listed pixels (index y * 4 + x), 0 elsewhere.
std::vector<float> depth(std::initializer_list<int> pixels, float mm, std::vector<float> base = {}) {
  if (base.empty()) base.assign(kW * kH, 0.0f);
  for (const int p : pixels) base[size_t(p)] = mm;
  return base;
}
DepthView view(const std::vector<float>& d) { return {d, kW, kH}; }
std::array<double, kVsdTaus> all(double e) {
  std::array<double, kVsdTaus> a;
  a.fill(e);
  return a;
}
void expect_errors(const std::array<double, kVsdTaus>& got, const std::array<double, kVsdTaus>& want) {
  for (int k = 0; k < kVsdTaus; ++k) EXPECT_NEAR(got[k], want[k], 1e-12) << "tau " << bop19_vsd_tau(k);
}

TEST(Vsd, APerfectEstimateHasNoError) {
  const auto object = depth({1, 2, 5, 6}, 500);
  expect_errors(vsd_errors(view(object), view(object), view(object), kK, kDiameter), all(0.0));
}

TEST(Vsd, AnEstimateWrongOnlyInDepthFailsTheTausBelowItsError) {
  // 22 mm behind: not visible by itself (22 > delta 15 from the test depth), but counted where the
  // truth is visible; every pixel 0.22 d apart: wrong for tau 0.05-0.20, right from 0.25.
  const auto truth = depth({1, 2, 5, 6}, 500), estimate = depth({1, 2, 5, 6}, 522);
  expect_errors(vsd_errors(view(truth), view(estimate), view(truth), kK, kDiameter),
                {1, 1, 1, 1, 0, 0, 0, 0, 0, 0});
}

TEST(Vsd, OcclusionIsNotAnErrorButHidingBehindItIs) {
  // An occluder 200 mm in front of the object's pixels 5 and 6: only 1 and 2 of the truth are
  // visible. The right pose has no error; one seen only where the occluder is has all union
  // pixels outside the intersection.
  const auto truth = depth({1, 2, 5, 6}, 500);
  const auto test = depth({5, 6}, 300, truth);
  expect_errors(vsd_errors(view(test), view(truth), view(truth), kK, kDiameter), all(0.0));
  const auto hidden = depth({5, 6}, 500);
  expect_errors(vsd_errors(view(test), view(hidden), view(truth), kK, kDiameter), all(1.0));
}

TEST(Vsd, MissingTestDepthCountsAsVisible) {
  // BOP19's visibility: without a measurement the model is visible. Truth at pixels 0-1, the
  // estimate at 1-2, the same depth: union 3, intersection 1 (no distance), error 2 / 3.
  const std::vector<float> none(kW * kH, 0.0f);
  expect_errors(vsd_errors(view(none), view(depth({1, 2}, 400)), view(depth({0, 1}, 400)), kK, kDiameter),
                all(2.0 / 3.0));
}

TEST(Vsd, AnEmptyUnionIsAFullError) {
  const std::vector<float> none(kW * kH, 0.0f);
  expect_errors(vsd_errors(view(none), view(none), view(none), kK, kDiameter), all(1.0));
}

TEST(Vsd, ImagesOfDifferentSizesAreRefused) {
  const std::vector<float> small(2, 0.0f), none(kW * kH, 0.0f);
  EXPECT_THROW(vsd_errors(view(none), {small, 2, 1}, view(none), kK, kDiameter), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
