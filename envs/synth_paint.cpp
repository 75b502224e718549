// Paints the images (envs/synth_paint.h): backgrounds (photographs, or random_background: envs/synth.h),
// the composite of the instances over them, occluders and noise.
#include "envs/synth_paint.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include <glm/glm.hpp>

namespace posefree {

// ---- backgrounds ----

namespace {

glm::vec3 random_colour(std::mt19937& rng) {
  std::uniform_real_distribution<float> level(0.0f, 255.0f);
  return {level(rng), level(rng), level(rng)};
}

// Low-frequency base: four random corner colours blended bilinearly.
void paint_gradient(std::vector<glm::vec3>& px, int w, int h, std::mt19937& rng) {
  const glm::vec3 c00 = random_colour(rng), c10 = random_colour(rng), c01 = random_colour(rng),
                  c11 = random_colour(rng);
  for (int y = 0; y < h; ++y) {
    const float fy = h > 1 ? float(y) / float(h - 1) : 0.5f;
    for (int x = 0; x < w; ++x) {
      const float fx = w > 1 ? float(x) / float(w - 1) : 0.5f;
      px[size_t(y) * w + x] = glm::mix(glm::mix(c00, c10, fx), glm::mix(c01, c11, fx), fy);
    }
  }
}

// One ellipse blended over `px`. Sizes are log-uniform from 1% to 35% of the image's smaller
// side, so that small ones clutter at the scale of the object's parts. A third carry stripes
// 3-30 px apart, as fine as the object's shading detail; the others a smooth colour ramp. Half
// have hard edges and half soft ones (up to 4 px), so neither edge kind singles out the object.
void paint_ellipse(std::vector<glm::vec3>& px, int w, int h, std::mt19937& rng) {
  using U = std::uniform_real_distribution<float>;
  const float side = float(std::min(w, h));
  const auto size = [&] { return side * std::exp(U(std::log(0.01f), std::log(0.35f))(rng)); };
  const glm::vec2 centre(U(-0.1f, 1.1f)(rng) * w, U(-0.1f, 1.1f)(rng) * h);
  const float a = std::max(1.0f, size()), b = std::max(1.0f, size());
  const float angle = U(0.0f, std::numbers::pi_v<float>)(rng);
  const glm::vec3 c0 = random_colour(rng), c1 = random_colour(rng);
  const float softness = U(0.0f, 1.0f)(rng) < 0.5f ? 0.0f : U(0.5f, 4.0f)(rng);  // pixels
  const bool stripes = U(0.0f, 1.0f)(rng) < 1.0f / 3.0f;
  const float wavenumber = 2.0f * std::numbers::pi_v<float> / U(3.0f, 30.0f)(rng);
  const float phase = U(0.0f, 2.0f * std::numbers::pi_v<float>)(rng);
  const float ca = std::cos(angle), sa = std::sin(angle), thin = std::min(a, b);
  // (1 - d) * thin approximates the distance inside the edge in pixels, d the elliptic radius;
  // a soft edge reaches half its softness beyond the ellipse.
  const float reach = std::max(a, b) * (1.0f + softness / thin) + 1.0f;
  const int x0 = std::max(0, int(centre.x - reach)), x1 = std::min(w - 1, int(centre.x + reach));
  const int y0 = std::max(0, int(centre.y - reach)), y1 = std::min(h - 1, int(centre.y + reach));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const float dx = float(x) - centre.x, dy = float(y) - centre.y;
      const float along = ca * dx + sa * dy, ex = along / a, ey = (ca * dy - sa * dx) / b;
      const float d = std::sqrt(ex * ex + ey * ey);
      const float alpha = softness == 0.0f ? float(d < 1.0f)
                                           : std::clamp((1.0f - d) * thin / softness + 0.5f, 0.0f, 1.0f);
      if (alpha <= 0.0f) continue;
      const float t = stripes ? 0.5f + 0.5f * std::sin(wavenumber * along + phase)
                              : std::clamp(0.5f + 0.5f * ex, 0.0f, 1.0f);
      glm::vec3& p = px[size_t(y) * w + x];
      p = glm::mix(p, glm::mix(c0, c1, t), alpha);
    }
}

}  // namespace

Image8 random_background(int width, int height, std::mt19937& rng) {
  std::vector<glm::vec3> px(size_t(width) * height);
  paint_gradient(px, width, height, rng);
  const int ellipses = std::uniform_int_distribution<int>(20, 60)(rng);
  for (int i = 0; i < ellipses; ++i) paint_ellipse(px, width, height, rng);
  Image8 out{width, height, 3, std::vector<uint8_t>(px.size() * 3)};
  for (size_t p = 0; p < px.size(); ++p)
    for (int ch = 0; ch < 3; ++ch)
      out.pixels[3 * p + ch] = uint8_t(std::clamp(std::lround(px[p][ch]), 0l, 255l));
  return out;
}

// ---- composition ----

namespace synth_detail {
namespace {

// Per pixel, 1 + the instance whose surface is nearest there, 0 where there is none (ties go to
// the earlier instance).
std::vector<uint8_t> nearest_instances(std::span<const InstanceRender> instances, size_t pixels) {
  std::vector<uint8_t> owner(pixels, 0);
  std::vector<float> nearest(instances.size() > 1 ? pixels : 0, std::numeric_limits<float>::infinity());
  for (size_t j = 0; j < instances.size(); ++j)
    for (size_t p = 0; p < pixels; ++p)
      if (instances[j].mask[p] && (nearest.empty() || instances[j].depth[p] < nearest[p])) {
        owner[p] = uint8_t(j + 1);
        if (!nearest.empty()) nearest[p] = instances[j].depth[p];
      }
  return owner;
}

// Each instance's shaded colour where it is the nearest, times the light's gain when there is one.
void composite(Image8& rgb, std::span<const uint8_t> owner, std::span<const InstanceRender> instances,
               const ImageLight* light) {
  for (size_t p = 0; p < owner.size(); ++p) {
    if (!owner[p]) continue;
    const uint8_t* colour = &instances[owner[p] - 1].colour[3 * p];
    for (int ch = 0; ch < 3; ++ch)
      rgb.pixels[3 * p + ch] =
          light ? uint8_t(std::clamp(std::lround(colour[ch] * light->gain[ch]), 0l, 255l)) : colour[ch];
  }
}

// An occluder's outline (pixel coordinates) around `centre`, its size 5-25% of `side` across:
// an ellipse (as a 48-gon) or a star-shaped polygon of 3-8 corners, half each, at a random turn.
std::vector<glm::dvec2> occluder_outline(glm::dvec2 centre, double side, std::mt19937& rng) {
  using U = std::uniform_real_distribution<double>;
  const double radius = 0.5 * side * U(0.05, 0.25)(rng), turn = U(0.0, 2 * std::numbers::pi)(rng);
  std::vector<glm::dvec2> outline;  // around the origin, unturned
  if (U(0.0, 1.0)(rng) < 0.5) {
    const double minor = U(0.4, 1.0)(rng);
    for (int i = 0; i < 48; ++i) {
      const double t = 2 * std::numbers::pi * i / 48;
      outline.push_back(radius * glm::dvec2(std::cos(t), minor * std::sin(t)));
    }
  } else {
    std::vector<double> angles(size_t(std::uniform_int_distribution<int>(3, 8)(rng)));
    for (double& a : angles) a = U(0.0, 2 * std::numbers::pi)(rng);
    std::sort(angles.begin(), angles.end());
    for (const double a : angles)
      outline.push_back(radius * U(0.5, 1.0)(rng) * glm::dvec2(std::cos(a), std::sin(a)));
  }
  const double ca = std::cos(turn), sa = std::sin(turn);
  for (glm::dvec2& q : outline) q = centre + glm::dvec2(ca * q.x - sa * q.y, sa * q.x + ca * q.y);
  return outline;
}

// Even-odd rule: whether point q lies inside the closed outline.
bool inside(std::span<const glm::dvec2> outline, glm::dvec2 q) {
  bool in = false;
  for (size_t i = 0, j = outline.size() - 1; i < outline.size(); j = i++) {
    const glm::dvec2 a = outline[i], b = outline[j];
    if ((a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) * (b.x - a.x) / (b.y - a.y)) in = !in;
  }
  return in;
}

// Where an occluder goes: with probability 1/2 on a random visible pixel of a random visible
// instance, else anywhere in the image.
glm::dvec2 occluder_centre(std::span<const uint8_t> owner, int width, int height, std::mt19937& rng) {
  using U = std::uniform_real_distribution<double>;
  if (U(0.0, 1.0)(rng) < 0.5) {
    std::vector<size_t> visible_pixels(256, 0);
    for (const uint8_t o : owner) ++visible_pixels[o];
    std::vector<int> visible;
    for (int j = 1; j < 256; ++j)
      if (visible_pixels[j]) visible.push_back(j);
    if (!visible.empty()) {
      const int j = visible[std::uniform_int_distribution<size_t>(0, visible.size() - 1)(rng)];
      size_t k = std::uniform_int_distribution<size_t>(0, visible_pixels[j] - 1)(rng);
      for (size_t p = 0; p < owner.size(); ++p)
        if (owner[p] == j && k-- == 0) return {double(p % width), double(p / width)};
    }
  }
  return {U(-0.5, width - 0.5)(rng), U(-0.5, height - 0.5)(rng)};
}

// Paints `count` flat-coloured occluders over `rgb` (pixel centres inside the outline) and
// clears `owner` under them, so that the masks see what they hide.
void paint_occluders(Image8& rgb, std::vector<uint8_t>& owner, int count, std::mt19937& rng) {
  const int w = rgb.width, h = rgb.height;
  for (int i = 0; i < count; ++i) {
    const glm::dvec2 centre = occluder_centre(owner, w, h, rng);
    const std::vector<glm::dvec2> outline = occluder_outline(centre, std::min(w, h), rng);
    const glm::vec3 colour = random_colour(rng);
    Box box;
    for (const glm::dvec2& q : outline) box = {glm::min(box.min, q), glm::max(box.max, q)};
    const int x0 = std::max(0, int(std::floor(box.min.x))), x1 = std::min(w - 1, int(std::ceil(box.max.x)));
    const int y0 = std::max(0, int(std::floor(box.min.y))), y1 = std::min(h - 1, int(std::ceil(box.max.y)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        if (!inside(outline, {double(x), double(y)})) continue;
        const size_t p = size_t(y) * w + x;
        owner[p] = 0;
        for (int ch = 0; ch < 3; ++ch) rgb.pixels[3 * p + ch] = uint8_t(std::lround(colour[ch]));
      }
  }
}

// One of the photographs, chosen and flipped by `rng`, at width x height (bilinear, pixel
// centres aligned, where its size differs).
Image8 photo_background(const std::vector<std::filesystem::path>& photos, int width, int height,
                        std::mt19937& rng) {
  const auto& path = photos[std::uniform_int_distribution<size_t>(0, photos.size() - 1)(rng)];
  const bool flip = std::bernoulli_distribution(0.5)(rng);
  const Image8 photo = read_image(path, 3);
  Image8 out{width, height, 3, std::vector<uint8_t>(size_t(width) * height * 3)};
  const double sx = double(photo.width) / width, sy = double(photo.height) / height;
  for (int y = 0; y < height; ++y) {
    const double fy = std::clamp((y + 0.5) * sy - 0.5, 0.0, double(photo.height - 1));
    const int y0 = int(fy), y1 = std::min(y0 + 1, photo.height - 1);
    const double wy = fy - y0;
    for (int x = 0; x < width; ++x) {
      const double fx = std::clamp((x + 0.5) * sx - 0.5, 0.0, double(photo.width - 1));
      const int x0 = int(fx), x1 = std::min(x0 + 1, photo.width - 1);
      const double wx = fx - x0;
      const int to = flip ? width - 1 - x : x;
      for (int ch = 0; ch < 3; ++ch) {
        const auto at = [&](int px, int py) { return double(photo.pixels[(size_t(py) * photo.width + px) * 3 + ch]); };
        const double v = (1 - wy) * ((1 - wx) * at(x0, y0) + wx * at(x1, y0)) + wy * ((1 - wx) * at(x0, y1) + wx * at(x1, y1));
        out.pixels[(size_t(y) * width + to) * 3 + ch] = uint8_t(std::lround(v));
      }
    }
  }
  return out;
}

// Sensor-like noise over everything, so that a noise-free region does not mark the object.
void add_noise(Image8& rgb, int amplitude, std::mt19937& rng) {
  if (amplitude == 0) return;
  std::uniform_int_distribution<int> noise(-amplitude, amplitude);
  for (uint8_t& v : rgb.pixels) v = uint8_t(std::clamp(int(v) + noise(rng), 0, 255));
}

}  // namespace

Composite compose(const SynthConfig& c, int im_id, std::span<const InstanceRender> instances,
                  const ImageLight* light) {
  std::seed_seq seeds{c.seed, uint32_t(im_id), kBackgroundStream};
  std::mt19937 rng(seeds);
  Composite out{c.backgrounds.empty() ? random_background(c.width, c.height, rng)
                                     : photo_background(c.backgrounds, c.width, c.height, rng),
                nearest_instances(instances, size_t(c.width) * c.height)};
  composite(out.rgb, out.owner, instances, light);
  if (c.occluders > 0) {
    std::seed_seq occluder_seeds{c.seed, uint32_t(im_id), kOccluderStream};
    std::mt19937 occluder_rng(occluder_seeds);
    paint_occluders(out.rgb, out.owner, c.occluders, occluder_rng);
  }
  add_noise(out.rgb, c.noise_amplitude, rng);
  return out;
}

}  // namespace synth_detail
}  // namespace posefree
