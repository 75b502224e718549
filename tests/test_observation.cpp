// The 8-channel zoomed state (envs/observation.h) on real frames of a real mesh (tests/test_data.h:
// LM-O's ape, else synthetic frames of the toy figure): every channel against a CPU reference crop (the target channel as a box and as a mask), rows
// placed by slot, batches split over several submissions, and refused input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>

#include <glm/gtc/quaternion.hpp>

#include "engine/image_io.h"
#include "envs/bop_dataset.h"
#include "envs/mask_scorer.h"
#include "envs/observation.h"
#include "envs/zoom.h"
#include "tests/gpu_test_util.h"
#include "tests/test_data.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

constexpr int kW = 128, kH = 96;
constexpr int kImageW = 640, kImageH = 480;

// One LM-O image with the ape's ground truth in it.
struct Episode {
  Image8 image;
  Intrinsics K;
  Pose gt;
  BoundingBox box;
};

// Four frames of the object, read once per test binary: on LM-O, scene 2 images where the ape
// sits near the left edge (387), the right edge (415) and in the middle (110, 322); on the
// synthetic test data (tests/test_data.h), its first four.
const std::vector<Episode>& episodes() {
  static const std::vector<Episode> list = [] {
    const BopDataset d = testing::open_test_dataset(0);
    std::vector<int> wanted{387, 415, 110, 322};
    if (!testing::test_data().real) {  // the same roles: the leftmost, the rightmost, two others
      std::vector<const BopImage*> by_x;
      for (const BopImage& image : d.images()) by_x.push_back(&image);
      const auto centre_x = [](const BopImage* im) {
        return im->annotations.at(0).bbox_obj.x + 0.5 * im->annotations.at(0).bbox_obj.width;
      };
      std::sort(by_x.begin(), by_x.end(), [&](auto* a, auto* b) { return centre_x(a) < centre_x(b); });
      const size_t n = by_x.size();
      wanted = {by_x[0]->im_id, by_x[n - 1]->im_id, by_x[n / 3]->im_id, by_x[2 * n / 3]->im_id};
    }
    std::vector<Episode> out;
    for (int im : wanted)
      for (const BopImage& image : d.images())
        if (image.im_id == im)
          out.push_back({read_image(image.rgb, 3), image.K, image.annotations.at(0).pose,
                         image.annotations.at(0).bbox_obj});
    return out;
  }();
  return list;
}

// The current pose of an episode: its ground truth moved off by a rotation about a tilted axis
// and a shift, as a refinement step would see it.
Pose perturbed(const Pose& gt, double degrees, const glm::dvec3& shift_mm) {
  Pose p = gt;
  p.R = glm::mat3_cast(glm::angleAxis(glm::radians(degrees), glm::normalize(glm::dvec3(1, 2, 0.5)))) * gt.R;
  p.t += shift_mm;
  return p;
}

// The full-image edge point that state pixel (i, j) stands for.
glm::dvec2 state_point(const Window& w, int i, int j) {
  return {w.x + (i + 0.5) * w.width / kW, w.y + (j + 0.5) * w.height / kH};
}

// Bilinear sample of channel c at edge point p: source pixel k is centred at k + 0.5, texels
// outside the image are black (the GPU sampler's clamp-to-border).
double bilinear(const Image8& img, glm::dvec2 p, int c) {
  const double u = p.x - 0.5, v = p.y - 0.5;
  const int x0 = int(std::floor(u)), y0 = int(std::floor(v));
  const double fx = u - x0, fy = v - y0;
  auto texel = [&](int x, int y) -> double {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return 0.0;
    return img.pixels[(size_t(y) * img.width + x) * 3 + c];
  };
  return (1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0)) +
         fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1));
}

uint8_t at(std::span<const uint8_t> state, int i, int j, int c) {
  return state[(size_t(j) * kW + i) * kStateChannels + c];
}

bool all_zero(std::span<const uint8_t> bytes) {
  return std::all_of(bytes.begin(), bytes.end(), [](uint8_t b) { return b == 0; });
}

class ObservationTest : public testing::VulkanTest {
 protected:

  // A renderer with episode s % 4 uploaded into every slot s.
  std::unique_ptr<ObservationRenderer> make(int capacity, int max_batch = 0) {
    auto obs = std::make_unique<ObservationRenderer>(
        ctx(), ObservationConfig{.width = kW, .height = kH, .max_batch = max_batch}, capacity,
        kImageW, kImageH);
    for (int s = 0; s < capacity; ++s) {
      const Episode& e = episodes()[s % 4];
      obs->upload_image(s, e.image.pixels, e.K);
    }
    return obs;
  }

  // The request of slot s: episode s % 4 at a pose and window that vary with s.
  static StateRequest request(int slot, double scale = 1.4) {
    const Episode& e = episodes()[slot % 4];
    const Pose pose = perturbed(e.gt, 3.0 + slot % 7, {2.0 * (slot % 5) - 4, 3.0 - slot % 3, 10.0});
    return {.slot = slot, .pose = pose, .window = zoom_window(pose, e.K, e.box, std::nullopt, {.scale = scale}),
            .box = e.box};
  }
};

TEST_F(ObservationTest, ChannelsMatchCpuReferenceCrop) {
  ASSERT_EQ(episodes().size(), 4u);
  // Zoomed out past the left image edge, past the right one, the default zoom, and a window
  // stretched to another aspect (x and y scale differ).
  std::vector<StateRequest> requests{request(0, 3.0), request(1, 4.0), request(2), request(3)};
  requests[3].window.height *= 1.6;
  EXPECT_LT(requests[0].window.x, 0.0);
  EXPECT_GT(requests[1].window.x + requests[1].window.width, double(kImageW));

  const auto owner = make(4);
  ObservationRenderer& obs = *owner;
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  obs.render(mesh, requests);

  std::vector<Hypothesis> hyps;
  for (const StateRequest& r : requests)
    hyps.push_back({r.pose, crop_intrinsics(episodes()[r.slot].K, r.window, kW, kH), -1});
  const auto cpu = cpu_rasterize(testing::object_mesh(), hyps, kW, kH);
  const auto exported = testing::render_on_gpu(ctx(), testing::object_mesh(), hyps, kW, kH, Rasterizer::kCompute, true);
  const size_t pixels = size_t(kW) * kH;

  double max_observed_diff = 0;
  size_t outside_pixels = 0, box_near_edge = 0, box_wrong = 0, mask_differing = 0, mask_union = 0;
  for (const StateRequest& r : requests) {
    SCOPED_TRACE("slot " + std::to_string(r.slot));
    const auto state = obs.state_of(r.slot);
    const Image8& img = episodes()[r.slot].image;
    std::vector<uint8_t> mask(pixels);
    for (int j = 0; j < kH; ++j)
      for (int i = 0; i < kW; ++i) {
        const glm::dvec2 p = state_point(r.window, i, j);
        for (int c = 0; c < 3; ++c)
          max_observed_diff = std::max(max_observed_diff, std::abs(at(state, i, j, c) - bilinear(img, p, c)));
        if (p.x < 0 || p.y < 0 || p.x > kImageW || p.y > kImageH) {
          ++outside_pixels;
          EXPECT_EQ(at(state, i, j, 0) | at(state, i, j, 1) | at(state, i, j, 2), 0);
        }
        const BoundingBox& b = r.box;
        const bool inside = p.x >= b.x && p.x < b.x + b.width && p.y >= b.y && p.y < b.y + b.height;
        const bool near_edge = std::min({std::abs(p.x - b.x), std::abs(p.x - (b.x + b.width)),
                                         std::abs(p.y - b.y), std::abs(p.y - (b.y + b.height))}) < 1e-3;
        if ((at(state, i, j, 3) == 255) != inside || (at(state, i, j, 3) != 0 && at(state, i, j, 3) != 255))
          ++(near_edge ? box_near_edge : box_wrong);
        mask[size_t(j) * kW + i] = at(state, i, j, 7);
      }
    // The rendered channels are the exporter's bytes for the same hypothesis, exactly.
    const size_t n = size_t(&r - requests.data());
    const auto want_mask = std::span(exported.mask).subspan(n * pixels, pixels);
    const auto want_color = std::span(exported.color).subspan(3 * n * pixels, 3 * pixels);
    size_t exporter_mismatch = 0, color_outside_mask = 0;
    for (size_t p = 0; p < pixels; ++p) {
      exporter_mismatch += mask[p] != want_mask[p];
      for (int c = 0; c < 3; ++c) {
        const uint8_t v = state[p * kStateChannels + 4 + c];
        exporter_mismatch += v != want_color[3 * p + c];
        color_outside_mask += mask[p] == 0 && v != 0;
      }
    }
    EXPECT_EQ(exporter_mismatch, 0u);
    EXPECT_EQ(color_outside_mask, 0u);
    // And the mask is the CPU reference's, but for the sliver of edge pixels
    // test_batch_renderer.cpp allows.
    const auto m = testing::compare_masks(mask, cpu.mask_of(int(n)));
    EXPECT_GT(m.union_pixels, 200u);
    EXPECT_LE(m.differing, 8 + m.union_pixels / 100);
    mask_differing += m.differing;
    mask_union += m.union_pixels;
  }
  std::printf("  observed RGB: max |GPU - CPU bilinear| = %.3f / 255 (%zu state pixels outside the "
              "image); box: %zu wrong, %zu differing within 1e-3 px of an edge; mask: %zu of %zu "
              "union pixels differ from the CPU raster\n",
              max_observed_diff, outside_pixels, box_wrong, box_near_edge, mask_differing, mask_union);
  EXPECT_LE(max_observed_diff, 2.0);
  EXPECT_GT(outside_pixels, 0u);
  EXPECT_EQ(box_wrong, 0u);
  EXPECT_LE(double(mask_differing), 0.002 * mask_union);
}

TEST_F(ObservationTest, MaskTargetChannelIsTheTargetMaskSampledBilinearly) {
  // Each slot's target: the CPU raster of the ground truth in a reward frame around its box, the
  // way MaskScorer keeps it; the frame is coarser than the state here, so the bilinear outline
  // has fractional values.
  constexpr int kFW = 96, kFH = 72;
  TargetMasks targets(ctx(), kFW, kFH, 4);
  std::vector<StateRequest> requests{request(0), request(1, 2.0), request(2), request(3)};
  std::vector<std::vector<uint8_t>> masks;
  for (StateRequest& r : requests) {
    const Episode& e = episodes()[r.slot];
    r.frame = frame_around(e.box, 2.0);
    const Hypothesis h{e.gt, crop_intrinsics(e.K, r.frame, kFW, kFH), -1};
    const auto cpu = cpu_rasterize(testing::object_mesh(), std::span(&h, 1), kFW, kFH);
    masks.emplace_back(cpu.mask_of(0).begin(), cpu.mask_of(0).end());
    targets.upload(r.slot, masks.back());
  }
  ObservationRenderer obs(
      ctx(), {.width = kW, .height = kH, .target_channel = TargetChannel::kMask}, 4, kImageW,
      kImageH, &targets);
  for (int s = 0; s < 4; ++s) obs.upload_image(s, episodes()[s].image.pixels, episodes()[s].K);
  const auto box_owner = make(4);
  // The box state with the target crops beside it (an auxiliary loss's label).
  ObservationRenderer cropped(
      ctx(), {.width = kW, .height = kH, .target_crops = true}, 4, kImageW, kImageH, &targets);
  for (int s = 0; s < 4; ++s) cropped.upload_image(s, episodes()[s].image.pixels, episodes()[s].K);
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  obs.render(mesh, requests);
  box_owner->render(mesh, requests);
  cropped.render(mesh, requests);
  EXPECT_TRUE(obs.target_crops().empty());
  ASSERT_EQ(cropped.target_crops().size(), size_t(4) * kW * kH);

  for (const StateRequest& r : requests) {
    SCOPED_TRACE("slot " + std::to_string(r.slot));
    const auto& m = masks[size_t(&r - requests.data())];
    auto texel = [&](int x, int y) -> double {
      return x >= 0 && y >= 0 && x < kFW && y < kFH && m[size_t(y) * kFW + x] ? 1.0 : 0.0;
    };
    const auto state = obs.state_of(r.slot), boxed = box_owner->state_of(r.slot);
    int max_diff = 0;
    size_t inside = 0, fractional = 0, other_channels_differ = 0, crops_differ = 0;
    for (int j = 0; j < kH; ++j)
      for (int i = 0; i < kW; ++i) {
        const glm::dvec2 p = state_point(r.window, i, j);
        const double u = (p.x - r.frame.x) * kFW / r.frame.width - 0.5;
        const double v = (p.y - r.frame.y) * kFH / r.frame.height - 0.5;
        const int x0 = int(std::floor(u)), y0 = int(std::floor(v));
        const double fx = u - x0, fy = v - y0;
        const double want = (1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0)) +
                            fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1));
        const int got = at(state, i, j, 3);
        max_diff = std::max(max_diff, std::abs(got - int(std::lround(want * 255))));
        inside += got == 255;
        fractional += got != 0 && got != 255;
        for (int c : {0, 1, 2, 4, 5, 6, 7}) other_channels_differ += at(state, i, j, c) != at(boxed, i, j, c);
        crops_differ += cropped.target_crops()[size_t(r.slot) * kW * kH + size_t(j) * kW + i] != got;
      }
    const auto with_crops = cropped.state_of(r.slot);
    EXPECT_TRUE(std::equal(with_crops.begin(), with_crops.end(), boxed.begin()))
        << "writing the crops changed the box state";
    EXPECT_EQ(crops_differ, 0u);  // the crops are exactly the mask channel
    EXPECT_LE(max_diff, 1);  // float rounding at exact halves
    EXPECT_GT(inside, 300u);
    EXPECT_GT(fractional, 30u);
    EXPECT_EQ(other_channels_differ, 0u);  // only channel 3 depends on the target channel
  }
}

TEST_F(ObservationTest, BoxCoverageIsTheAreaOfEachPixelInsideTheBox) {
  // The default zoom, a zoomed-out window and one stretched to another aspect (x and y scale
  // differ), so that the box's edges fall at different fractions of a state pixel.
  std::vector<StateRequest> requests{request(0), request(1, 2.5), request(2), request(3)};
  requests[3].window.height *= 1.6;
  ObservationRenderer obs(ctx(), {.width = kW, .height = kH, .box_coverage = true}, 4, kImageW, kImageH);
  for (int s = 0; s < 4; ++s) obs.upload_image(s, episodes()[s].image.pixels, episodes()[s].K);
  const auto point_owner = make(4);
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  obs.render(mesh, requests);
  point_owner->render(mesh, requests);

  // One axis of the CPU reference: the length of the pixel's footprint [lo, lo + step] inside
  // [b0, b1], over step.
  auto fraction = [](double lo, double step, double b0, double b1) {
    return std::clamp((std::min(lo + step, b1) - std::max(lo, b0)) / step, 0.0, 1.0);
  };
  for (const StateRequest& r : requests) {
    SCOPED_TRACE("slot " + std::to_string(r.slot));
    const auto state = obs.state_of(r.slot), point = point_owner->state_of(r.slot);
    const BoundingBox& b = r.box;
    const double sx = r.window.width / kW, sy = r.window.height / kH;
    int max_diff = 0;
    size_t full = 0, fractional = 0, other_channels_differ = 0;
    double area = 0;
    for (int j = 0; j < kH; ++j)
      for (int i = 0; i < kW; ++i) {
        const double want = fraction(r.window.x + i * sx, sx, b.x, b.x + b.width) *
                            fraction(r.window.y + j * sy, sy, b.y, b.y + b.height);
        const int got = at(state, i, j, 3);
        max_diff = std::max(max_diff, std::abs(got - int(std::lround(want * 255))));
        full += got == 255;
        fractional += got != 0 && got != 255;
        area += got / 255.0;
        for (int c : {0, 1, 2, 4, 5, 6, 7}) other_channels_differ += at(state, i, j, c) != at(point, i, j, c);
      }
    EXPECT_LE(max_diff, 1);  // float rounding
    EXPECT_GT(full, 300u);
    EXPECT_GT(fractional, 30u);  // the edges: the point fill has none
    // The channel's sum is the box's area in state pixels, to the rounding of its edge pixels.
    EXPECT_NEAR(area, b.width / sx * (b.height / sy), 0.5 / 255 * fractional + 1e-6);
    EXPECT_EQ(other_channels_differ, 0u);  // only channel 3 changes
  }
}

TEST_F(ObservationTest, RowsArePlacedBySlot) {
  const auto owner = make(4);
  ObservationRenderer& obs = *owner;
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  EXPECT_TRUE(all_zero(obs.states()));
  const std::vector<StateRequest> requests{request(3), request(0)};
  obs.render(mesh, requests);
  EXPECT_EQ(obs.states().size(), size_t(4) * kW * kH * kStateChannels);
  EXPECT_TRUE(all_zero(obs.state_of(1)));
  EXPECT_TRUE(all_zero(obs.state_of(2)));
  // Each row is what a one-slot renderer makes of that request alone.
  for (const StateRequest& r : requests) {
    ObservationRenderer single(ctx(), {.width = kW, .height = kH}, 1, kImageW, kImageH);
    const Episode& e = episodes()[r.slot % 4];
    single.upload_image(0, e.image.pixels, e.K);
    StateRequest alone = r;
    alone.slot = 0;
    single.render(mesh, std::span(&alone, 1));
    const auto got = obs.state_of(r.slot), want = single.state_of(0);
    EXPECT_TRUE(std::equal(got.begin(), got.end(), want.begin())) << "slot " << r.slot;
  }
  // A later render of other slots leaves these rows as they were.
  const std::vector<uint8_t> row3(obs.state_of(3).begin(), obs.state_of(3).end());
  const StateRequest other = request(1);
  obs.render(mesh, std::span(&other, 1));
  EXPECT_FALSE(all_zero(obs.state_of(1)));
  EXPECT_TRUE(std::equal(row3.begin(), row3.end(), obs.state_of(3).begin()));
  EXPECT_THROW(obs.state_of(4), std::out_of_range);
}

TEST_F(ObservationTest, BatchesLargerThanTheRendererAreSplit) {
  const auto split_owner = make(5, 2), whole_owner = make(5);
  ObservationRenderer &split = *split_owner, &whole = *whole_owner;
  EXPECT_EQ(split.max_batch(), 2);
  EXPECT_EQ(whole.max_batch(), 5);
  const std::vector<StateRequest> requests{request(4), request(1), request(3), request(0), request(2)};
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  split.render(mesh, requests);  // three submissions
  whole.render(mesh, requests);  // one
  const auto a = split.states(), b = whole.states();
  EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin(), b.end()));
  for (int s = 0; s < 5; ++s) EXPECT_FALSE(all_zero(split.state_of(s))) << s;
}

// Runs `f`, expecting std::invalid_argument with `needle` in its message.
template <typename F>
void expect_invalid(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST_F(ObservationTest, BadInputIsRejected) {
  ObservationRenderer obs(ctx(), {.width = kW, .height = kH}, 3, kImageW, kImageH);
  const Episode& e = episodes()[0];
  expect_invalid([&] { obs.upload_image(3, e.image.pixels, e.K); }, "slot 3 is out of range");
  expect_invalid([&] { obs.upload_image(0, std::span(e.image.pixels).first(1000), e.K); },
                 "expected 640x480 RGB");
  expect_invalid([&] { obs.upload_image(0, e.image.pixels, Intrinsics{}); }, "intrinsics");
  obs.upload_image(0, e.image.pixels, e.K);
  obs.upload_image(1, e.image.pixels, e.K);
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  auto render = [&](std::vector<StateRequest> requests) { obs.render(mesh, requests); };
  StateRequest ok = request(0);
  StateRequest unknown = ok, nan_pose = ok, bad_window = ok, out_of_range = ok;
  unknown.slot = 2;
  out_of_range.slot = -1;
  nan_pose.pose.t.x = std::nan("");
  bad_window.window.width = 0;
  StateRequest second = ok;
  second.slot = 1;
  expect_invalid([&] { render({ok, unknown}); }, "no image has been uploaded");
  expect_invalid([&] { render({out_of_range}); }, "slot out of range");
  expect_invalid([&] { render({ok, second, ok}); }, "repeated slot");
  expect_invalid([&] { render({nan_pose}); }, "invalid pose");
  expect_invalid([&] { render({bad_window}); }, "window is not finite and positive");
  // Nothing was rendered by the refused calls.
  EXPECT_TRUE(all_zero(obs.states()));

  const ObservationConfig with_mask{.width = kW, .height = kH, .target_channel = TargetChannel::kMask};
  expect_invalid([&] { ObservationRenderer(ctx(), with_mask, 3, kImageW, kImageH); },
                 "needs the target masks of all 3 slots (none given)");
  const ObservationConfig with_crops{.width = kW, .height = kH, .target_crops = true};
  expect_invalid([&] { ObservationRenderer(ctx(), with_crops, 3, kImageW, kImageH); },
                 "the target crops need the target masks of all 3 slots (none given)");
  TargetMasks two(ctx(), 8, 8, 2);
  expect_invalid([&] { ObservationRenderer(ctx(), with_mask, 3, kImageW, kImageH, &two); },
                 "(given 2)");
  TargetMasks three(ctx(), 8, 8, 3);
  ObservationRenderer masked(ctx(), with_mask, 3, kImageW, kImageH, &three);
  masked.upload_image(0, e.image.pixels, e.K);
  StateRequest no_frame = ok;
  no_frame.frame = {};
  expect_invalid([&] { masked.render(mesh, std::span(&no_frame, 1)); },
                 "target frame is not finite and positive");
}

TEST_F(ObservationTest, CapacityBeyondTheDeviceIsRefusedWithTheSizes) {
  const int too_many = int(ctx().limits().maxStorageBufferRange / (kW * kH * kStateChannels)) + 1;
  try {
    ObservationRenderer obs(ctx(), {.width = kW, .height = kH}, too_many, kImageW, kImageH);
    ADD_FAILURE() << "capacity " << too_many << " was accepted";
  } catch (const vulkan::VulkanError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(std::to_string(too_many) + " states of 128x96"), std::string::npos) << message;
    EXPECT_NE(message.find("use a capacity of at most " + std::to_string(too_many - 1)),
              std::string::npos) << message;
  }
}

}  // namespace
}  // namespace posefree
