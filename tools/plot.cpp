// Line charts drawn without plotting tools. The chart is laid out once in pixel coordinates and
// painted through a small Canvas interface with two backends, a raster (saved as PNG) and SVG
// markup, so both files show the same picture. Text uses stb_easy_font's bitmap glyphs.
#include "tools/plot.h"

#include "engine/image_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <span>
#include <stdexcept>

#include <stb/stb_easy_font.h>

namespace posefree::plot {
namespace {

struct Rgb {
  uint8_t r, g, b;
};
struct Point {
  double x, y;
};
struct Box {
  double x0, y0, x1, y1;
};

// Okabe and Ito's palette, distinguishable under the common colour-vision deficiencies; yellow
// goes last because it is faint on white. Marker shapes cycle as well, so series stay apart in
// grayscale print.
constexpr Rgb kPalette[] = {{0, 114, 178},  {213, 94, 0},    {0, 158, 115}, {230, 159, 0},
                            {204, 121, 167}, {86, 180, 233}, {0, 0, 0},     {240, 228, 66}};
enum class Marker { circle, square, diamond, triangle };
constexpr Marker kMarkers[] = {Marker::circle, Marker::square, Marker::diamond, Marker::triangle};

constexpr Rgb kWhite{255, 255, 255}, kInk{51, 51, 51}, kGrid{222, 222, 222}, kMinorGrid{240, 240, 240},
              kLegendBorder{190, 190, 190};

// Sizes in pixels. Text sizes are stb_easy_font units times a scale; its capitals are 7 units tall.
constexpr int kLabelScale = 2, kTitleScale = 3, kCapUnits = 7;
constexpr double kLineWidth = 2, kMarkerRadius = 4.5, kMarkerHalo = 1.5;
constexpr int kPad = 16, kTickLength = 5, kTickGap = 6, kLabelGap = 12;
// Data never touches the frame: the axis range maps to the plot area shrunk by this much.
constexpr double kInset = 12;
// Legend geometry: sample line length, padding, row pitch, distance from the frame.
constexpr int kLegendSample = 30, kLegendPad = 10, kLegendRow = 24, kLegendMargin = 10, kLegendColumnGap = 20;
// SVG font size giving roughly the bitmap font's cap height (a sans-serif cap is ~0.72 em).
constexpr double kSvgFontPerScale = kCapUnits / 0.72;

// ---- Text ------------------------------------------------------------------------------------

// stb_easy_font indexes a table by character, so anything outside printable ASCII becomes one
// '?' per UTF-8 code point (continuation bytes are dropped).
std::string printable(const std::string& text) {
  std::string out;
  for (const char c : text) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte >= 32 && byte <= 126) out += c;
    else if ((byte & 0xC0) != 0x80) out += '?';
  }
  return out;
}

// The filled rectangles that draw `text`, in font units, origin at the top-left of the text.
std::vector<Box> glyph_quads(const std::string& text) {
  std::string ascii = printable(text);
  // Each quad is 4 vertices of 16 bytes (x, y, z floats and an RGBA colour); no glyph has
  // more than a dozen quads.
  constexpr size_t kQuadBytes = 64;
  std::vector<char> buffer(kQuadBytes * 16 * (ascii.size() + 1));
  const int quads = stb_easy_font_print(0, 0, ascii.data(), nullptr, buffer.data(), int(buffer.size()));
  std::vector<Box> boxes(size_t(std::max(quads, 0)));
  for (size_t q = 0; q < boxes.size(); ++q) {
    float v[16];  // vertices 0 and 2 are opposite corners
    std::memcpy(v, buffer.data() + q * kQuadBytes, sizeof v);
    boxes[q] = {v[0], v[1], v[8], v[9]};
  }
  return boxes;
}

// Width of the ink (not the advance, which has trailing space), in font units.
double ink_width(std::span<const Box> quads) {
  double width = 0;
  for (const Box& q : quads) width = std::max(width, q.x1);
  return width;
}

double text_width(const std::string& text, int scale) { return ink_width(glyph_quads(text)) * scale; }

// Where a text goes relative to its anchor point, in the text's own frame: align_x is the
// fraction along the text (0 start, 0.5 middle, 1 end), align_y the fraction of the capital
// height (0 top, 0.5 middle, 1 baseline). Vertical text reads bottom to top, rotated about the
// anchor.
struct TextStyle {
  int scale = kLabelScale;
  double align_x = 0, align_y = 0;
  bool vertical = false;
};

// ---- Markers ---------------------------------------------------------------------------------

// Outline of a polygon marker around the origin, sized to about the area of a circle of
// radius r; empty for the circle.
std::vector<Point> marker_outline(Marker shape, double r) {
  switch (shape) {
    case Marker::square: {
      const double a = 0.886 * r;
      return {{-a, -a}, {a, -a}, {a, a}, {-a, a}};
    }
    case Marker::diamond: {
      const double a = 1.25 * r;
      return {{0, -a}, {a, 0}, {0, a}, {-a, 0}};
    }
    case Marker::triangle: {
      const double a = 0.7 * r;  // apothem; the centroid sits on the data point
      return {{0, -2 * a}, {1.732 * a, a}, {-1.732 * a, a}};
    }
    case Marker::circle: break;
  }
  return {};
}

// ---- Canvas backends -------------------------------------------------------------------------

class Canvas {
 public:
  virtual ~Canvas() = default;
  virtual void fill_rect(Box box, Rgb colour) = 0;
  // A kLineWidth line through `points`.
  virtual void polyline(std::span<const Point> points, Rgb colour) = 0;
  // A kMarkerRadius marker with a white halo that separates it from lines beneath.
  virtual void marker(Point at, Marker shape, Rgb colour) = 0;
  virtual void text(Point at, const std::string& text, const TextStyle& style, Rgb colour) = 0;
};

double distance_to_segment(Point p, Point a, Point b) {
  const double dx = b.x - a.x, dy = b.y - a.y, len2 = dx * dx + dy * dy;
  const double t = len2 > 0 ? std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / len2, 0.0, 1.0) : 0.0;
  return std::hypot(p.x - a.x - t * dx, p.y - a.y - t * dy);
}

// Signed distance (negative inside) from p to a marker centred at the origin: a circle of
// radius r when `outline` is empty, else that convex polygon, by the largest distance to an
// edge line (exact enough for the one-pixel anti-aliasing ramp).
double marker_distance(Point p, std::span<const Point> outline, double r) {
  if (outline.empty()) return std::hypot(p.x, p.y) - r;
  double distance = -1e30;
  for (size_t i = 0; i < outline.size(); ++i) {
    const Point a = outline[i], b = outline[(i + 1) % outline.size()];
    double nx = b.y - a.y, ny = a.x - b.x;
    const double len = std::hypot(nx, ny);
    if (nx * a.x + ny * a.y < 0) nx = -nx, ny = -ny;  // point the normal away from the centre
    distance = std::max(distance, (nx * (p.x - a.x) + ny * (p.y - a.y)) / len);
  }
  return distance;
}

// An RGB raster; pixel (i, j) covers [i, i + 1) x [j, j + 1), so its centre is (i + 0.5, j + 0.5).
class Raster final : public Canvas {
 public:
  Raster(int width, int height) : width_(width), height_(height), rgb_(size_t(width) * height * 3, 255) {}
  const std::vector<uint8_t>& pixels() const { return rgb_; }

  void fill_rect(Box box, Rgb colour) override {
    const int x0 = std::max(0, int(std::lround(box.x0))), x1 = std::min(width_, int(std::lround(box.x1)));
    const int y0 = std::max(0, int(std::lround(box.y0))), y1 = std::min(height_, int(std::lround(box.y1)));
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) blend(x, y, colour, 1);
  }

  // Coverage is the maximum over segments, so joints are not painted twice and stay smooth.
  void polyline(std::span<const Point> points, Rgb colour) override {
    if (points.size() < 2) return;
    Box bounds{points[0].x, points[0].y, points[0].x, points[0].y};
    for (const Point& p : points)
      bounds = {std::min(bounds.x0, p.x), std::min(bounds.y0, p.y), std::max(bounds.x1, p.x),
                std::max(bounds.y1, p.y)};
    const int x0 = clamp_x(bounds.x0 - kLineWidth), x1 = clamp_x(bounds.x1 + kLineWidth) + 1;
    const int y0 = clamp_y(bounds.y0 - kLineWidth), y1 = clamp_y(bounds.y1 + kLineWidth) + 1;
    const int span_x = x1 - x0;
    std::vector<float> coverage(size_t(span_x) * (y1 - y0), 0.0f);
    for (size_t i = 0; i + 1 < points.size(); ++i) {
      const Point a = points[i], b = points[i + 1];
      const int sx0 = clamp_x(std::min(a.x, b.x) - kLineWidth), sx1 = clamp_x(std::max(a.x, b.x) + kLineWidth);
      const int sy0 = clamp_y(std::min(a.y, b.y) - kLineWidth), sy1 = clamp_y(std::max(a.y, b.y) + kLineWidth);
      for (int y = sy0; y <= sy1; ++y)
        for (int x = sx0; x <= sx1; ++x) {
          const double d = distance_to_segment({x + 0.5, y + 0.5}, a, b);
          float& c = coverage[size_t(y - y0) * span_x + (x - x0)];
          c = std::max(c, float(std::clamp(kLineWidth / 2 + 0.5 - d, 0.0, 1.0)));
        }
    }
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) blend(x, y, colour, coverage[size_t(y - y0) * span_x + (x - x0)]);
  }

  void marker(Point at, Marker shape, Rgb colour) override {
    const std::vector<Point> outline = marker_outline(shape, kMarkerRadius);
    auto distance = [&](Point p) { return marker_distance(p, outline, kMarkerRadius); };
    paint_shape(at, kMarkerRadius + kMarkerHalo, kWhite, [&](Point p) { return distance(p) - kMarkerHalo; });
    paint_shape(at, kMarkerRadius, colour, distance);
  }

  void text(Point at, const std::string& text, const TextStyle& style, Rgb colour) override {
    const std::vector<Box> quads = glyph_quads(text);
    const int s = style.scale;
    // Top-left of the text in its own frame, snapped to whole pixels so strokes stay even.
    const long u0 = std::lround(-style.align_x * ink_width(quads) * s);
    const long v0 = std::lround(-style.align_y * kCapUnits * s);
    const long ax = std::lround(at.x), ay = std::lround(at.y);
    for (const Box& q : quads) {
      const double u_lo = u0 + q.x0 * s, u_hi = u0 + q.x1 * s, v_lo = v0 + q.y0 * s, v_hi = v0 + q.y1 * s;
      fill_rect(style.vertical ? Box{ax + v_lo, ay - u_hi, ax + v_hi, ay - u_lo}
                               : Box{ax + u_lo, ay + v_lo, ax + u_hi, ay + v_hi},
                colour);
    }
  }

 private:
  int clamp_x(double x) const { return std::clamp(int(std::floor(x)), 0, width_ - 1); }
  int clamp_y(double y) const { return std::clamp(int(std::floor(y)), 0, height_ - 1); }

  void blend(int x, int y, Rgb colour, double alpha) {
    if (alpha <= 0) return;
    uint8_t* p = &rgb_[(size_t(y) * width_ + x) * 3];
    const uint8_t c[3] = {colour.r, colour.g, colour.b};
    for (int k = 0; k < 3; ++k) p[k] = uint8_t(std::lround(p[k] + (c[k] - p[k]) * std::min(alpha, 1.0)));
  }

  // Fills the pixels within `radius` + 1 of `centre` by coverage from a signed distance
  // (pixels, negative inside) given relative to the centre.
  template <class SignedDistance>
  void paint_shape(Point centre, double radius, Rgb colour, SignedDistance distance) {
    for (int y = clamp_y(centre.y - radius - 1); y <= clamp_y(centre.y + radius + 1); ++y)
      for (int x = clamp_x(centre.x - radius - 1); x <= clamp_x(centre.x + radius + 1); ++x)
        blend(x, y, colour, std::clamp(0.5 - distance({x + 0.5 - centre.x, y + 0.5 - centre.y}), 0.0, 1.0));
  }

  int width_, height_;
  std::vector<uint8_t> rgb_;
};

std::string svg_number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2f", v);
  std::string s = buffer;
  s.erase(s.find_last_not_of('0') + 1);
  if (s.back() == '.') s.pop_back();
  return s == "-0" ? "0" : s;
}

std::string svg_colour(Rgb c) {
  char buffer[8];
  std::snprintf(buffer, sizeof buffer, "#%02x%02x%02x", c.r, c.g, c.b);
  return buffer;
}

// Escapes markup characters; control characters, which XML forbids, become spaces.
std::string xml_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (static_cast<unsigned char>(c) < 32) c = ' ';
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

class Svg final : public Canvas {
 public:
  Svg(int width, int height) {
    out_ = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(width) + "\" height=\"" +
           std::to_string(height) + "\" viewBox=\"0 0 " + std::to_string(width) + " " +
           std::to_string(height) + "\">\n<g font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\">\n";
  }
  std::string finish() { return out_ + "</g>\n</svg>\n"; }

  void fill_rect(Box box, Rgb colour) override {
    out_ += "<rect x=\"" + svg_number(box.x0) + "\" y=\"" + svg_number(box.y0) + "\" width=\"" +
            svg_number(box.x1 - box.x0) + "\" height=\"" + svg_number(box.y1 - box.y0) + "\" fill=\"" +
            svg_colour(colour) + "\"/>\n";
  }

  void polyline(std::span<const Point> points, Rgb colour) override {
    if (points.size() < 2) return;
    out_ += "<polyline fill=\"none\" stroke=\"" + svg_colour(colour) + "\" stroke-width=\"" +
            svg_number(kLineWidth) + "\" stroke-linejoin=\"round\" stroke-linecap=\"round\" points=\"";
    for (const Point& p : points) out_ += svg_number(p.x) + "," + svg_number(p.y) + " ";
    out_ += "\"/>\n";
  }

  // paint-order puts the white stroke under the fill, so only its outer half shows as a halo.
  void marker(Point at, Marker shape, Rgb colour) override {
    const std::string paint = " fill=\"" + svg_colour(colour) + "\" stroke=\"white\" stroke-width=\"" +
                              svg_number(2 * kMarkerHalo) + "\" paint-order=\"stroke\"/>\n";
    const std::vector<Point> outline = marker_outline(shape, kMarkerRadius);
    if (outline.empty()) {
      out_ += "<circle cx=\"" + svg_number(at.x) + "\" cy=\"" + svg_number(at.y) + "\" r=\"" +
              svg_number(kMarkerRadius) + "\"" + paint;
      return;
    }
    out_ += "<polygon points=\"";
    for (const Point& p : outline) out_ += svg_number(at.x + p.x) + "," + svg_number(at.y + p.y) + " ";
    out_ += "\"" + paint;
  }

  // The text is placed by its baseline; a vertical one is rotated about the anchor.
  void text(Point at, const std::string& text, const TextStyle& style, Rgb colour) override {
    const char* anchor = style.align_x < 0.25 ? "start" : style.align_x > 0.75 ? "end" : "middle";
    const double baseline = at.y + (1 - style.align_y) * kCapUnits * style.scale;
    out_ += "<text x=\"" + svg_number(at.x) + "\" y=\"" + svg_number(baseline) + "\" font-size=\"" +
            svg_number(kSvgFontPerScale * style.scale) + "\" text-anchor=\"" + anchor + "\" fill=\"" +
            svg_colour(colour) + "\"";
    if (style.vertical) out_ += " transform=\"rotate(-90 " + svg_number(at.x) + " " + svg_number(at.y) + ")\"";
    out_ += ">" + xml_escape(text) + "</text>\n";
  }

 private:
  std::string out_;
};

// ---- Axes and ticks --------------------------------------------------------------------------

struct Tick {
  double value;
  double resolution;  // the step it is shown to: the tick step, or its power of ten on log axes
  std::string label;  // empty where it would collide with a neighbour's
};

struct Axis {
  double lo = 0, hi = 1;
  bool log = false;
  std::vector<Tick> major;
  std::vector<double> minor;  // unlabelled, drawn as faint grid lines

  double fraction(double v) const {
    return log ? (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo)) : (v - lo) / (hi - lo);
  }
};

// "1.5e6" rather than printf's "1.50e+06".
std::string compact_scientific(double v, int significant) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.*e", std::max(significant - 1, 0), v);
  std::string s = buffer;
  const size_t e = s.find('e');
  std::string mantissa = s.substr(0, e);
  if (mantissa.find('.') != std::string::npos) {
    mantissa.erase(mantissa.find_last_not_of('0') + 1);
    if (mantissa.back() == '.') mantissa.pop_back();
  }
  return mantissa + "e" + std::to_string(std::stoi(s.substr(e + 1)));
}

// Formats a tick value to its resolution, in compact scientific notation when the axis asks.
std::string format_tick(const Tick& tick, bool scientific) {
  if (std::abs(tick.value) < tick.resolution * 1e-6) return "0";
  const int resolution_exp = int(std::floor(std::log10(tick.resolution) + 1e-9));
  if (scientific) {
    const int value_exp = int(std::floor(std::log10(std::abs(tick.value)) + 1e-9));
    return compact_scientific(tick.value, std::clamp(value_exp - resolution_exp + 1, 1, 6));
  }
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.*f", std::clamp(-resolution_exp, 0, 9), tick.value);
  return buffer;
}

// One notation per axis, so "500000" never sits beside "1e6": scientific once any label would
// need more than six digits before or three zeros after the point.
void label_ticks(Axis& axis) {
  double largest = 0;
  for (const Tick& t : axis.major) largest = std::max(largest, std::abs(t.value));
  const bool scientific = largest >= 1e6 || largest < 1e-3;
  for (Tick& t : axis.major) t.label = format_tick(t, scientific);
}

// 1, 2 or 5 times a power of ten, whichever is nearest to giving `target` intervals.
double nice_step(double span, int target) {
  const double raw = span / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double normalised = raw / magnitude;
  return magnitude * (normalised < 1.5 ? 1 : normalised < 3 ? 2 : normalised < 7 ? 5 : 10);
}

bool within(const Axis& axis, double v) {
  const double slack = 1e-9 * (axis.log ? v : axis.hi - axis.lo);
  return v >= axis.lo - slack && v <= axis.hi + slack;
}

void linear_ticks(Axis& axis, int target) {
  const double step = nice_step(axis.hi - axis.lo, target);
  const double first = std::ceil(axis.lo / step - 1e-9), last = std::floor(axis.hi / step + 1e-9);
  // Counted rather than stepped: at magnitudes like 1e18 adding one to `first` changes nothing.
  const int count = int(std::min(last - first + 1, 4.0 * target));
  for (int i = 0; i < count; ++i) axis.major.push_back({(first + i) * step, step, {}});
}

// Multiples m * 10^k (m from `mantissas`) inside the axis range.
std::vector<double> mantissa_ticks(const Axis& axis, std::span<const int> mantissas) {
  std::vector<double> ticks;
  const int e0 = int(std::floor(std::log10(axis.lo))), e1 = int(std::ceil(std::log10(axis.hi)));
  for (int e = e0; e <= e1; ++e)
    for (int m : mantissas)
      if (const double v = m * std::pow(10.0, e); within(axis, v)) ticks.push_back(v);
  return ticks;
}

void set_log_major(Axis& axis, const std::vector<double>& values) {
  for (double v : values) axis.major.push_back({v, std::pow(10.0, std::floor(std::log10(v) + 1e-9)), {}});
}

// Log ticks, in order of preference: 1-2-5 steps when they fit in `target` ticks (a range of
// a decade or two); otherwise powers of ten, every `stride`-th labelled; for less than a
// decade, every integer multiple of a power of ten; failing all, linear steps.
void log_ticks(Axis& axis, int target) {
  static constexpr int k125[] = {1, 2, 5}, kOther[] = {3, 4, 6, 7, 8, 9}, kAll[] = {1, 2, 3, 4, 5, 6, 7, 8, 9},
                       kNotOne[] = {2, 3, 4, 5, 6, 7, 8, 9};
  const std::vector<double> steps125 = mantissa_ticks(axis, k125);
  if (steps125.size() >= 3 && int(steps125.size()) <= target) {
    set_log_major(axis, steps125);
    axis.minor = mantissa_ticks(axis, kOther);
    return;
  }
  if (int(steps125.size()) > target) {
    const double decades = std::log10(axis.hi) - std::log10(axis.lo);
    const int stride = std::max(1, int(std::ceil(decades / target)));
    std::vector<double> powers;
    for (int e = int(std::floor(std::log10(axis.lo))); e <= int(std::ceil(std::log10(axis.hi))); ++e) {
      const double v = std::pow(10.0, e);
      if (!within(axis, v)) continue;
      if (e % stride == 0) powers.push_back(v);
      else axis.minor.push_back(v);
    }
    set_log_major(axis, powers);
    if (stride == 1) axis.minor = mantissa_ticks(axis, kNotOne);
    return;
  }
  if (const std::vector<double> all = mantissa_ticks(axis, kAll); all.size() >= 3) {
    set_log_major(axis, all);
    return;
  }
  linear_ticks(axis, target);
}

// An axis over the data range [lo, hi], widened when the data has a single value. Ticks are
// chosen over that range padded by 5%, and the axis then grows to the outermost ticks, so data
// ending just short of a tick (98000 below 100000) still gets the tick and its label.
Axis make_axis(double lo, double hi, bool log, int target) {
  if (lo == hi) {
    if (log) lo /= 2, hi *= 2;
    else {
      const double pad = lo == 0 ? 1 : std::abs(lo) * 0.1;
      lo -= pad, hi += pad;
    }
  }
  Axis axis;
  axis.log = log;
  if (log) {
    const double pad = std::pow(10.0, 0.05 * std::log10(hi / lo));
    axis.lo = lo / pad, axis.hi = hi * pad;
    log_ticks(axis, target);
  } else {
    const double pad = 0.05 * (hi - lo);
    axis.lo = lo - pad, axis.hi = hi + pad;
    linear_ticks(axis, target);
  }
  axis.lo = axis.major.empty() ? lo : std::min(lo, axis.major.front().value);
  axis.hi = axis.major.empty() ? hi : std::max(hi, axis.major.back().value);
  std::erase_if(axis.minor, [&](double v) { return !within(axis, v); });
  label_ticks(axis);
  return axis;
}

// ---- Layout ----------------------------------------------------------------------------------

// The series' plottable points in data units, split where a point had to be skipped, so gaps
// show instead of lines bridging over them.
using Runs = std::vector<std::vector<Point>>;

bool plottable(double x, double y, const LineChart& chart) {
  return std::isfinite(x) && std::isfinite(y) && (!chart.log_x || x > 0) && (!chart.log_y || y > 0);
}

Runs plottable_runs(const Series& series, const LineChart& chart) {
  if (series.x.size() != series.y.size())
    throw std::runtime_error("chart '" + chart.title + "': series '" + series.label + "' has " +
                             std::to_string(series.x.size()) + " x values and " +
                             std::to_string(series.y.size()) + " y values");
  Runs runs(1);
  for (size_t i = 0; i < series.x.size(); ++i) {
    if (plottable(series.x[i], series.y[i], chart)) runs.back().push_back({series.x[i], series.y[i]});
    else if (!runs.back().empty()) runs.emplace_back();
  }
  if (runs.back().empty()) runs.pop_back();
  return runs;
}

struct Layout {
  int width, height;
  int title_scale;
  Box plot;  // the framed plot area
  Axis x, y;

  Point to_pixel(Point data) const {
    return {plot.x0 + kInset + x.fraction(data.x) * (plot.x1 - plot.x0 - 2 * kInset),
            plot.y1 - kInset - y.fraction(data.y) * (plot.y1 - plot.y0 - 2 * kInset)};
  }
};

constexpr int cap_height(int scale) { return kCapUnits * scale; }

double max_label_width(const Axis& axis) {
  double width = 0;
  for (const Tick& t : axis.major) width = std::max(width, text_width(t.label, kLabelScale));
  return width;
}

// Clears labels that would collide with the last label kept, walking up the axis; `extent`
// is a label's size along the axis and `position` a tick's pixel coordinate.
template <class Extent, class Position>
void thin_labels(Axis& axis, Extent extent, Position position) {
  const Tick* kept = nullptr;
  for (Tick& t : axis.major) {
    if (kept && std::abs(position(t.value) - position(kept->value)) <
                    (extent(*kept) + extent(t)) / 2 + kTickGap)
      t.label.clear();
    else kept = &t;
  }
}

Layout make_layout(const LineChart& chart, const std::vector<Runs>& series) {
  Box data{INFINITY, INFINITY, -INFINITY, -INFINITY};
  for (const Runs& runs : series)
    for (const auto& run : runs)
      for (const Point& p : run)
        data = {std::min(data.x0, p.x), std::min(data.y0, p.y), std::max(data.x1, p.x), std::max(data.y1, p.y)};

  // A title too wide for the chart falls back to the label size.
  const int title_scale =
      text_width(chart.title, kTitleScale) <= chart.width - 2 * kPad ? kTitleScale : kLabelScale;
  Layout layout{chart.width, chart.height, title_scale, {}, {}, {}};
  // About one tick per 120 px across and 80 px up: room for labels without crowding.
  layout.x = make_axis(data.x0, data.x1, chart.log_x, std::max(3, chart.width / 120));
  layout.y = make_axis(data.y0, data.y1, chart.log_y, std::max(3, chart.height / 80));

  const int cap = cap_height(kLabelScale);
  const double left = kPad + (chart.y_label.empty() ? 0 : cap + kLabelGap) + max_label_width(layout.y) +
                      kTickGap + kTickLength;
  const double top = kPad + (chart.title.empty() ? 0 : cap_height(title_scale) + kLabelGap);
  // Room below the x tick labels for descenders (2 font units).
  const double bottom = kTickLength + kTickGap + cap + 2 * kLabelScale +
                        (chart.x_label.empty() ? 0 : kLabelGap + cap) + kPad;
  // The last x label is centred on its tick, kInset inside the frame, and may stick out.
  const double last_label = layout.x.major.empty() ? 0 : text_width(layout.x.major.back().label, kLabelScale);
  const double right = std::max<double>(kPad, last_label / 2 - kInset + kPad / 2);
  layout.plot = {std::round(left), std::round(top), std::round(chart.width - right),
                 std::round(chart.height - bottom)};
  thin_labels(
      layout.x, [](const Tick& t) { return text_width(t.label, kLabelScale); },
      [&](double v) { return layout.to_pixel({v, layout.y.lo}).x; });
  thin_labels(
      layout.y, [](const Tick&) { return double(cap); }, [&](double v) { return layout.to_pixel({layout.x.lo, v}).y; });
  return layout;
}

// ---- Painting --------------------------------------------------------------------------------

Rgb series_colour(size_t i) { return kPalette[i % std::size(kPalette)]; }
Marker series_marker(size_t i) { return kMarkers[i % std::size(kMarkers)]; }

// One-pixel grid line or tick, on the pixel column/row containing the coordinate.
Box vertical_line(double x, double y0, double y1) { return {std::floor(x), y0, std::floor(x) + 1, y1}; }
Box horizontal_line(double y, double x0, double x1) { return {x0, std::floor(y), x1, std::floor(y) + 1}; }

void paint_axes(const Layout& l, Canvas& canvas) {
  const Box& p = l.plot;
  for (double v : l.x.minor) canvas.fill_rect(vertical_line(l.to_pixel({v, l.y.lo}).x, p.y0, p.y1), kMinorGrid);
  for (double v : l.y.minor) canvas.fill_rect(horizontal_line(l.to_pixel({l.x.lo, v}).y, p.x0, p.x1), kMinorGrid);
  const TextStyle below{kLabelScale, 0.5, 0, false}, left_of{kLabelScale, 1, 0.5, false};
  for (const Tick& t : l.x.major) {
    const double x = l.to_pixel({t.value, l.y.lo}).x;
    canvas.fill_rect(vertical_line(x, p.y0, p.y1), kGrid);
    canvas.fill_rect(vertical_line(x, p.y1, p.y1 + kTickLength), kInk);
    if (!t.label.empty()) canvas.text({std::floor(x) + 0.5, p.y1 + kTickLength + kTickGap}, t.label, below, kInk);
  }
  for (const Tick& t : l.y.major) {
    const double y = l.to_pixel({l.x.lo, t.value}).y;
    canvas.fill_rect(horizontal_line(y, p.x0, p.x1), kGrid);
    canvas.fill_rect(horizontal_line(y, p.x0 - kTickLength, p.x0), kInk);
    if (!t.label.empty()) canvas.text({p.x0 - kTickLength - kTickGap, std::floor(y) + 0.5}, t.label, left_of, kInk);
  }
  // Frame on top of the grid.
  canvas.fill_rect({p.x0 - 1, p.y0 - 1, p.x1 + 1, p.y0}, kInk);
  canvas.fill_rect({p.x0 - 1, p.y1, p.x1 + 1, p.y1 + 1}, kInk);
  canvas.fill_rect({p.x0 - 1, p.y0, p.x0, p.y1}, kInk);
  canvas.fill_rect({p.x1, p.y0, p.x1 + 1, p.y1}, kInk);
}

// Centred over the plot area, shifted as needed to stay inside the chart.
double centred_x(const Layout& l, const std::string& text, int scale) {
  const double half = text_width(text, scale) / 2;
  return std::clamp((l.plot.x0 + l.plot.x1) / 2, kPad + half, std::max(kPad + half, l.width - kPad - half));
}

void paint_titles(const LineChart& chart, const Layout& l, Canvas& canvas) {
  if (!chart.title.empty())
    canvas.text({centred_x(l, chart.title, l.title_scale), double(kPad)}, chart.title,
                {l.title_scale, 0.5, 0, false}, kInk);
  if (!chart.x_label.empty())
    canvas.text({centred_x(l, chart.x_label, kLabelScale), l.height - kPad - double(cap_height(kLabelScale))},
                chart.x_label, {kLabelScale, 0.5, 0, false}, kInk);
  if (!chart.y_label.empty())
    canvas.text({double(kPad), (l.plot.y0 + l.plot.y1) / 2}, chart.y_label, {kLabelScale, 0.5, 0, true}, kInk);
}

using PixelRuns = std::vector<std::vector<Point>>;

void paint_series(const std::vector<PixelRuns>& series, Canvas& canvas) {
  // All lines first, then all markers, so no line hides a marker.
  for (size_t i = 0; i < series.size(); ++i)
    for (const auto& run : series[i]) canvas.polyline(run, series_colour(i));
  for (size_t i = 0; i < series.size(); ++i)
    for (const auto& run : series[i])
      for (const Point& p : run) canvas.marker(p, series_marker(i), series_colour(i));
}

// How much of the drawn data a box would hide: line samples every few pixels, markers heavier.
double overlap(const Box& box, const std::vector<PixelRuns>& series) {
  auto inside = [&](Point p) {
    return p.x >= box.x0 - kMarkerRadius && p.x <= box.x1 + kMarkerRadius && p.y >= box.y0 - kMarkerRadius &&
           p.y <= box.y1 + kMarkerRadius;
  };
  double score = 0;
  for (const PixelRuns& runs : series)
    for (const auto& run : runs)
      for (size_t i = 0; i < run.size(); ++i) {
        score += 4 * inside(run[i]);
        if (i + 1 == run.size()) break;
        const Point a = run[i], b = run[i + 1];
        const int samples = std::max(1, int(std::hypot(b.x - a.x, b.y - a.y) / 3));
        for (int k = 1; k < samples; ++k) {
          const double t = double(k) / samples;
          score += inside({a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)});
        }
      }
  return score;
}

// Distance from a legend position to the nearest corner of the range it may take.
double corner_distance(double x, double y, const Box& range) {
  return std::min(x - range.x0, range.x1 - x) + std::min(y - range.y0, range.y1 - y);
}

// Top-left of a w x h legend along the inside of the plot frame, where it hides the least
// data; among equally good places, the one nearest a corner, top right first.
Point place_legend(const Layout& l, double w, double h, const std::vector<PixelRuns>& series) {
  const Box range{l.plot.x0 + kLegendMargin, l.plot.y0 + kLegendMargin, l.plot.x1 - kLegendMargin - w,
                  l.plot.y1 - kLegendMargin - h};
  std::vector<Point> candidates = {{range.x1, range.y0}, {range.x0, range.y0}, {range.x1, range.y1},
                                   {range.x0, range.y1}};
  constexpr double kStep = 8;
  for (double x = range.x0; x <= range.x1; x += kStep) candidates.insert(candidates.end(), {{x, range.y0}, {x, range.y1}});
  for (double y = range.y0; y <= range.y1; y += kStep) candidates.insert(candidates.end(), {{range.x0, y}, {range.x1, y}});
  Point best = candidates.front();
  double best_score = INFINITY, best_distance = INFINITY;
  for (const Point& c : candidates) {
    const double score = overlap({c.x, c.y, c.x + w, c.y + h}, series);
    const double distance = corner_distance(c.x, c.y, range);
    if (score < best_score || (score == best_score && distance < best_distance))
      best = c, best_score = score, best_distance = distance;
  }
  return {std::round(best.x), std::round(best.y)};
}

void paint_legend(const LineChart& chart, const Layout& l, const std::vector<PixelRuns>& series,
                  Canvas& canvas) {
  std::vector<size_t> entries;
  double label_width = 0;
  for (size_t i = 0; i < chart.series.size(); ++i)
    if (!chart.series[i].label.empty()) {
      entries.push_back(i);
      label_width = std::max(label_width, text_width(chart.series[i].label, kLabelScale));
    }
  if (entries.empty()) return;

  // As many rows as fit the plot's height; more entries go into further columns.
  const int cap = cap_height(kLabelScale);
  const double room = l.plot.y1 - l.plot.y0 - 2 * (kLegendMargin + kLegendPad) - cap;
  const size_t rows_fit = std::max<size_t>(1, size_t(std::max(room, 0.0) / kLegendRow) + 1);
  const size_t columns = (entries.size() + rows_fit - 1) / rows_fit;
  const size_t rows = (entries.size() + columns - 1) / columns;
  const double column_width = kLegendSample + kLabelGap + label_width;
  const double w = std::round(2 * kLegendPad + columns * column_width + (columns - 1) * kLegendColumnGap);
  const double h = 2 * kLegendPad + (rows - 1) * kLegendRow + cap;
  const Point at = place_legend(l, w, h, series);

  canvas.fill_rect({at.x - 1, at.y - 1, at.x + w + 1, at.y + h + 1}, kLegendBorder);
  canvas.fill_rect({at.x, at.y, at.x + w, at.y + h}, kWhite);
  for (size_t k = 0; k < entries.size(); ++k) {
    const size_t i = entries[k];
    const double x = at.x + kLegendPad + double(k / rows) * (column_width + kLegendColumnGap);
    const double centre_y = at.y + kLegendPad + double(k % rows) * kLegendRow + cap / 2.0;
    const Point sample[2] = {{x, centre_y}, {x + kLegendSample, centre_y}};
    canvas.polyline(sample, series_colour(i));
    canvas.marker({x + kLegendSample / 2.0, centre_y}, series_marker(i), series_colour(i));
    canvas.text({x + kLegendSample + kLabelGap, centre_y}, chart.series[i].label, {kLabelScale, 0, 0.5, false},
                kInk);
  }
}

void paint_chart(const LineChart& chart, const Layout& layout, const std::vector<Runs>& series, Canvas& canvas) {
  std::vector<PixelRuns> pixels;
  for (const Runs& runs : series) {
    PixelRuns& mapped = pixels.emplace_back();
    for (const auto& run : runs) {
      auto& out = mapped.emplace_back();
      for (const Point& p : run) out.push_back(layout.to_pixel(p));
    }
  }
  canvas.fill_rect({0, 0, double(layout.width), double(layout.height)}, kWhite);
  paint_axes(layout, canvas);
  paint_series(pixels, canvas);
  paint_legend(chart, layout, pixels, canvas);
  paint_titles(chart, layout, canvas);
}

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void write_text_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw std::runtime_error(path.string() + ": cannot write chart");
}

}  // namespace

void write_chart(const LineChart& chart, const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext != ".png" && ext != ".svg")
    throw std::runtime_error(path.string() + ": chart files must end in .png or .svg");
  // Below this there is no room for tick labels around a plot area.
  constexpr int kMinWidth = 240, kMinHeight = 180;
  if (chart.width < kMinWidth || chart.height < kMinHeight)
    throw std::runtime_error("chart '" + chart.title + "': " + std::to_string(chart.width) + "x" +
                             std::to_string(chart.height) + " is too small (at least " +
                             std::to_string(kMinWidth) + "x" + std::to_string(kMinHeight) + ")");
  std::vector<Runs> series;
  bool any_point = false;
  for (const Series& s : chart.series) {
    series.push_back(plottable_runs(s, chart));
    any_point |= !series.back().empty();
  }
  if (!any_point) throw std::runtime_error("chart '" + chart.title + "' has no plottable points");

  const Layout layout = make_layout(chart, series);
  if (ext == ".svg") {
    Svg svg(chart.width, chart.height);
    paint_chart(chart, layout, series, svg);
    write_text_file(path, svg.finish());
  } else {
    Raster raster(chart.width, chart.height);
    paint_chart(chart, layout, series, raster);
    write_png(path, raster.pixels(), chart.width, chart.height, 3);
  }
}

}  // namespace posefree::plot
