// The charts of posefree train, eval and bench render (tools/plot.cpp, PLplot): the files come out
// at the asked size with every series drawn in its colour, and bad charts are refused by name.
#include "tools/plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

#include "engine/image_io.h"
#include "tests/error_message.h"
#include "tests/scratch_dir.h"

namespace posefree::plot {
namespace {

size_t pixels_of(const Image8& im, uint8_t r, uint8_t g, uint8_t b) {
  size_t n = 0;
  for (size_t i = 0; i + 2 < im.pixels.size(); i += 3)
    n += im.pixels[i] == r && im.pixels[i + 1] == g && im.pixels[i + 2] == b;
  return n;
}

LineChart two_series() {
  return {"Training", "iteration", "IoU", false, false,
          {{"final IoU", {1, 2, 3, 4}, {0.2, 0.4, 0.5, 0.6}}, {"goal rate", {1, 2, 3, 4}, {0, 0.1, 0.1, 0.3}}}};
}

TEST(Plot, PngHasTheSizeAndEverySeriesColour) {
  testing::ScratchDir dir("posefree_plot");
  LineChart chart = two_series();
  chart.width = 640, chart.height = 400;
  write_chart(chart, dir.path() / "chart.png");
  const Image8 im = read_image(dir.path() / "chart.png", 3);
  EXPECT_EQ(im.width, 640);
  EXPECT_EQ(im.height, 400);
  EXPECT_GT(pixels_of(im, 255, 255, 255), im.pixels.size() / 3 / 2);  // a white page
  EXPECT_GT(pixels_of(im, 0, 114, 178), 100u);  // the first series' blue (lines, markers, legend)
  EXPECT_GT(pixels_of(im, 213, 94, 0), 100u);   // the second's vermilion
}

TEST(Plot, SvgIsWrittenAsSvg) {
  testing::ScratchDir dir("posefree_plot_svg");
  write_chart(two_series(), dir.path() / "chart.svg");
  std::ifstream in(dir.path() / "chart.svg");
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("<svg"), std::string::npos);
  EXPECT_NE(text.find("width=\"900pt\""), std::string::npos);
}

TEST(Plot, LogAxesSkipPointsTheyCannotShow) {
  // Throughput charts: a zero or a NaN is left out (a gap), not an error and not a crash.
  testing::ScratchDir dir("posefree_plot_log");
  const LineChart chart{"Throughput", "batch", "hypotheses/s", true, true,
                        {{"vulkan", {1, 4, 16, 64}, {300, 0, NAN, 4000}}, {"cpu", {0, 256}, {9000, 9300}}}};
  write_chart(chart, dir.path() / "log.png");
  EXPECT_EQ(read_image(dir.path() / "log.png", 3).width, 900);
}

TEST(Plot, BadChartsAreRefusedByName) {
  testing::ScratchDir dir("posefree_plot_bad");
  LineChart mismatched = two_series();
  mismatched.series[1].y.pop_back();
  EXPECT_NE(testing::error_message<std::runtime_error>([&] { write_chart(mismatched, dir.path() / "a.png"); })
                .find("series 'goal rate' has 4 x values and 3 y values"),
            std::string::npos);
  const LineChart empty{"Nothing", "x", "y", true, false, {{"zeros", {0, -1}, {1, 2}}}};
  EXPECT_NE(testing::error_message<std::runtime_error>([&] { write_chart(empty, dir.path() / "b.png"); })
                .find("'Nothing' has no plottable points"),
            std::string::npos);
  EXPECT_NE(testing::error_message<std::runtime_error>([&] { write_chart(two_series(), dir.path() / "c.jpg"); })
                .find("must end in .png or .svg"),
            std::string::npos);
  LineChart tiny = two_series();
  tiny.width = 100;
  EXPECT_NE(testing::error_message<std::runtime_error>([&] { write_chart(tiny, dir.path() / "d.png"); })
                .find("too small"),
            std::string::npos);
  // 28 series would push the axes off the page under their legend (PLplot printed errors and
  // wrote a broken chart); 27 still fit in three columns.
  LineChart crowded = two_series();
  while (crowded.series.size() < 28) crowded.series.push_back(crowded.series[0]);
  EXPECT_NE(testing::error_message<std::runtime_error>([&] { write_chart(crowded, dir.path() / "e.png"); })
                .find("28 series are more than its legend holds"),
            std::string::npos);
  crowded.series.pop_back();
  EXPECT_NO_THROW(write_chart(crowded, dir.path() / "f.png"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "a.png"));
}

}  // namespace
}  // namespace posefree::plot
