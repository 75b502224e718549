// DeepIM's zoom-in window (envs/zoom.h) on hand-computed cases.
#include <gtest/gtest.h>

#include "envs/zoom.h"

namespace posefree {
namespace {

// Camera with the translation projecting to (99.5, 49.5) in OpenCV coordinates, (100, 50) in
// edge coordinates: K = (100, 100, 99.5, 49.5) and t on the optical axis at 1 m.
constexpr Intrinsics kK{100, 100, 99.5, 49.5};
Pose on_axis() {
  Pose p;
  p.t = {0, 0, 1000};
  return p;
}

TEST(ZoomWindow, TallBoxSetsTheHeight) {
  // Box [90, 110) x [20, 80): up 30, down 30, left/right 10 / (4/3) = 7.5 -> half-height 30.
  const Window w = zoom_window(on_axis(), kK, {90, 20, 20, 60}, std::nullopt);
  EXPECT_DOUBLE_EQ(w.height, 2 * 1.4 * 30);
  EXPECT_DOUBLE_EQ(w.width, w.height * 4.0 / 3.0);
  EXPECT_DOUBLE_EQ(w.x + w.width / 2, 100.0);  // centred on the projected translation
  EXPECT_DOUBLE_EQ(w.y + w.height / 2, 50.0);
}

TEST(ZoomWindow, WideBoxSetsTheWidthThroughTheAspect) {
  // Box [40, 130) x [45, 55): left 60 -> 60 * 0.75 = 45 beats up/down 5 and right 30 * 0.75.
  const Window w = zoom_window(on_axis(), kK, {40, 45, 90, 10}, std::nullopt);
  EXPECT_DOUBLE_EQ(w.height, 2 * 1.4 * 45);
  EXPECT_DOUBLE_EQ(w.width, 2 * 1.4 * 45 * 4.0 / 3.0);
}

TEST(ZoomWindow, RenderedBoxCountsToo) {
  const BoundingBox observed{95, 45, 10, 10};   // extents 5
  const BoundingBox rendered{100, 50, 10, 40};  // down 40
  const Window w = zoom_window(on_axis(), kK, observed, rendered);
  EXPECT_DOUBLE_EQ(w.height, 2 * 1.4 * 40);
  // The window depends on the pose's projection, not the boxes' centre.
  EXPECT_DOUBLE_EQ(w.y + w.height / 2, 50.0);
}

TEST(ZoomWindow, TinyOrAbsentObjectGetsTheMinimum) {
  const Window w = zoom_window(on_axis(), kK, {100, 50, 1, 1}, std::nullopt);
  EXPECT_DOUBLE_EQ(w.height, 2 * 1.4 * ZoomConfig{}.min_half_height_px);
}

TEST(ZoomWindow, ConfigChangesScaleAndAspect) {
  const ZoomConfig square{.scale = 1.0, .aspect = 1.0, .min_half_height_px = 1.0};
  const Window w = zoom_window(on_axis(), kK, {80, 40, 40, 20}, std::nullopt, square);
  EXPECT_DOUBLE_EQ(w.height, 40.0);  // left/right 20 at aspect 1
  EXPECT_DOUBLE_EQ(w.width, 40.0);
}

TEST(ZoomWindow, BadInputIsRejected) {
  Pose behind = on_axis();
  behind.t.z = -5;
  EXPECT_THROW(zoom_window(behind, kK, {0, 0, 10, 10}, std::nullopt), std::invalid_argument);
  EXPECT_THROW(zoom_window(on_axis(), kK, {0, 0, 10, 10}, std::nullopt, {.scale = 0}),
               std::invalid_argument);
}

}  // namespace
}  // namespace posefree
