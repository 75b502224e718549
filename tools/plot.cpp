// Line charts through PLplot (Debian's libplplot-dev with its cairo driver: pngcairo, svgcairo).
// This file only maps a LineChart onto PLplot's calls: page, colours, axes, lines, legend.
#include "tools/plot.h"

#include <plplot/plplot.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/atomic_file.h"
#include "engine/text.h"

namespace posefree::plot {
namespace {

struct Rgb {
  int r, g, b;
};

// Okabe and Ito's palette, distinguishable under the common colour-vision deficiencies; yellow
// goes last because it is faint on white. Marker shapes cycle as well, so series stay apart in
// grayscale print.
constexpr Rgb kPalette[] = {{0, 114, 178},  {213, 94, 0},    {0, 158, 115}, {230, 159, 0},
                            {204, 121, 167}, {86, 180, 233}, {0, 0, 0},     {240, 228, 66}};
constexpr int kColours = int(std::size(kPalette));
const char* const kMarkers[] = {"●", "■", "◆", "▲"};
// cmap0 indices: PLplot draws the background in 0; the rest are ours.
enum Colour { kBackground = 0, kInk = 1, kGrid = 2, kFirstSeries = 3 };

// A series' plottable points (finite; positive on a log axis, as log10), split where a point is
// skipped so that gaps show instead of lines bridging over them.
using Run = std::vector<std::pair<double, double>>;

std::vector<Run> plottable_runs(const Series& s, const LineChart& chart) {
  if (s.x.size() != s.y.size())
    throw std::runtime_error("chart '" + chart.title + "': series '" + s.label + "' has " +
                             std::to_string(s.x.size()) + " x values and " + std::to_string(s.y.size()) +
                             " y values");
  std::vector<Run> runs(1);
  for (size_t i = 0; i < s.x.size(); ++i) {
    double x = s.x[i], y = s.y[i];
    const bool ok = std::isfinite(x) && std::isfinite(y) && (!chart.log_x || x > 0) && (!chart.log_y || y > 0);
    if (!ok) {
      if (!runs.back().empty()) runs.emplace_back();
      continue;
    }
    runs.back().emplace_back(chart.log_x ? std::log10(x) : x, chart.log_y ? std::log10(y) : y);
  }
  if (runs.back().empty()) runs.pop_back();
  return runs;
}

// The data range, padded by 5% (a flat series gets a unit range) so no point sits on the frame.
std::pair<double, double> padded(double lo, double hi) {
  if (hi - lo < 1e-12) lo -= 0.5, hi += 0.5;
  const double pad = 0.05 * (hi - lo);
  return {lo - pad, hi + pad};
}

// Draws `chart` into `path` as `ext` (".png" or ".svg").
void draw_chart(const LineChart& chart, const std::filesystem::path& path, const std::string& ext) {
  constexpr int kMinWidth = 240, kMinHeight = 180;  // room for tick labels around a plot area
  if (chart.width < kMinWidth || chart.height < kMinHeight)
    throw std::runtime_error("chart '" + chart.title + "': " + std::to_string(chart.width) + "x" +
                             std::to_string(chart.height) + " is too small (at least " + std::to_string(kMinWidth) +
                             "x" + std::to_string(kMinHeight) + ")");
  std::vector<std::vector<Run>> runs;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const Series& s : chart.series) {
    runs.push_back(plottable_runs(s, chart));
    for (const Run& run : runs.back())
      for (const auto& [x, y] : run) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  if (!(x0 <= x1)) throw std::runtime_error("chart '" + chart.title + "' has no plottable points");
  // The legend goes below the axes in two columns (three beyond 12 series); its rows take the
  // bottom of the page, and the axes keep at least 30% of it.
  const int n = int(chart.series.size());
  const int columns = n > 12 ? 3 : std::min(n, 2), rows = (n + columns - 1) / std::max(columns, 1);
  const double legend_height = 0.045 * rows, bottom = 0.17 + legend_height, top = 0.91;
  if (top - bottom < 0.3)
    throw std::runtime_error("chart '" + chart.title + "': " + std::to_string(n) +
                             " series are more than its legend holds (at most 27)");
  const auto [wx0, wx1] = padded(x0, x1);
  const auto [wy0, wy1] = padded(y0, y1);

  // A stream of its own, so a chart never inherits another's settings.
  PLINT previous = 0, stream = 0;
  plgstrm(&previous);
  plmkstrm(&stream);
  if (stream < 0) throw std::runtime_error(path.string() + ": PLplot has no free stream");
  plsdev(ext == ".png" ? "pngcairo" : "svgcairo");
  plsfnam(path.c_str());
  plspage(0, 0, chart.width, chart.height, 0, 0);
  plscmap0n(kFirstSeries + kColours);
  plscol0(kBackground, 255, 255, 255);
  plscol0(kInk, 51, 51, 51);
  plscol0(kGrid, 222, 222, 222);
  for (int i = 0; i < kColours; ++i) plscol0(kFirstSeries + i, kPalette[i].r, kPalette[i].g, kPalette[i].b);
  plinit();
  pladv(0);

  plvpor(0.10, 0.97, bottom, top);
  plwind(wx0, wx1, wy0, wy1);
  // A log axis labels its decades 1, 10, 100 ("f": fixed point), not 10^k.
  const std::string log_x = chart.log_x ? "lf" : "", log_y = chart.log_y ? "lf" : "";
  plcol0(kGrid);
  plwidth(1);
  plbox(("g" + log_x).c_str(), 0, 0, ("g" + log_y).c_str(), 0, 0);
  plcol0(kInk);
  plbox(("bcnst" + log_x).c_str(), 0, 0, ("bcnstv" + log_y).c_str(), 0, 0);
  pllab(chart.x_label.c_str(), chart.y_label.c_str(), chart.title.c_str());

  std::vector<PLINT> opts, colours, styles, symbol_colours, symbol_numbers;
  std::vector<PLFLT> widths, symbol_scales;
  std::vector<const char*> labels, symbols;
  for (int i = 0; i < n; ++i) {
    const int colour = kFirstSeries + i % kColours;
    const char* marker = kMarkers[i % std::size(kMarkers)];
    plcol0(colour);
    plwidth(2);
    for (const Run& run : runs[size_t(i)]) {
      std::vector<PLFLT> x, y;
      for (const auto& [px, py] : run) x.push_back(px), y.push_back(py);
      if (x.size() > 1) plline(PLINT(x.size()), x.data(), y.data());
      plstring(PLINT(x.size()), x.data(), y.data(), marker);
    }
    opts.push_back(PL_LEGEND_LINE | PL_LEGEND_SYMBOL);
    colours.push_back(colour), styles.push_back(1), widths.push_back(2);
    symbol_colours.push_back(colour), symbol_scales.push_back(1), symbol_numbers.push_back(1);
    labels.push_back(chart.series[size_t(i)].label.c_str()), symbols.push_back(marker);
  }
  if (n > 0) {
    std::vector<PLINT> text_colours(size_t(n), kInk);
    PLFLT legend_width = 0, legend_h = 0;
    plcol0(kInk);
    // Below the x axis' label: 0.12 of the page, in units of the plot area's height.
    pllegend(&legend_width, &legend_h, 0, PL_POSITION_OUTSIDE | PL_POSITION_BOTTOM, 0,
             0.12 / (top - bottom),
             0.06, kBackground, kInk, 1, rows, columns, n, opts.data(), 1.0, 0.85, 2.0, 0, text_colours.data(),
             labels.data(), nullptr, nullptr, nullptr, nullptr, colours.data(), styles.data(), widths.data(),
             symbol_colours.data(), symbol_scales.data(), symbol_numbers.data(), symbols.data());
  }
  plend1();
  plsstrm(previous);
  if (!std::filesystem::exists(path) || std::filesystem::file_size(path) == 0)
    throw std::runtime_error(path.string() + ": cannot write chart");
}

}  // namespace

void write_chart(const LineChart& chart, const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext != ".png" && ext != ".svg")
    throw std::runtime_error(path.string() + ": chart files must end in .png or .svg");
  // PLplot writes the file itself: into PATH.tmp, renamed once the chart is whole.
  replace_file_atomically(path, [&](const std::filesystem::path& tmp) { draw_chart(chart, tmp, ext); });
}

}  // namespace posefree::plot
