#include "envs/coco_rle.h"

#include <limits>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace posefree {
namespace {

using nlohmann::json;

constexpr int64_t kMaxCount = std::numeric_limits<uint32_t>::max();

// Counts are at most 2^32 - 1, so a stored difference needs 34 bits with its sign: 7 characters.
// More than 12 would shift past 64 bits; anything that long is not pycocotools' output anyway.
constexpr int kMaxCharactersPerValue = 12;

void check_size(int height, int width) {
  if (height <= 0 || width <= 0)
    throw std::invalid_argument(fmt::format("COCO RLE: size {} x {} (height x width) is not positive", height, width));
}

// The sum in 64 bits: a few 32-bit counts already overflow 32.
uint64_t total(std::span<const uint32_t> counts) {
  uint64_t sum = 0;
  for (const uint32_t c : counts) sum += c;
  return sum;
}

void check_total(const CocoRle& rle) {
  check_size(rle.height, rle.width);
  const uint64_t sum = total(rle.counts), pixels = uint64_t(rle.height) * uint64_t(rle.width);
  if (sum != pixels)
    throw std::invalid_argument(fmt::format("COCO RLE: {} counts add up to {} pixels, but size {} x {} (height x "
                                            "width) has {}",
                                            rle.counts.size(), sum, rle.height, rle.width, pixels));
}

std::string describe(const json& j) {
  return j.is_array() ? fmt::format("an array of {}", j.size()) : std::string(j.type_name());
}

// A positive integer of "size".
int size_entry(const json& size, size_t i) {
  const json& v = size[i];
  if (!v.is_number_integer() || v.get<int64_t>() <= 0 || v.get<int64_t>() > std::numeric_limits<int>::max())
    throw std::invalid_argument(fmt::format("\"size\"[{}] must be a positive integer, got {}", i, v.dump()));
  return v.get<int>();
}

}  // namespace

std::vector<uint8_t> decode_rle(const CocoRle& rle) {
  check_total(rle);
  const size_t h = size_t(rle.height), w = size_t(rle.width);
  std::vector<uint8_t> mask(h * w, 0);
  // Walk the runs in column-major order; (x, y) is the pixel at run index `pos`.
  size_t pos = 0, x = 0, y = 0;
  bool inside = false;
  for (const uint32_t count : rle.counts) {
    if (inside) {
      for (uint32_t i = 0; i < count; ++i) {
        mask[y * w + x] = 255;
        if (++y == h) y = 0, ++x;
      }
      pos += count;
    } else {
      pos += count;
      x = pos / h, y = pos % h;
    }
    inside = !inside;
  }
  return mask;
}

CocoRle encode_rle(std::span<const uint8_t> mask, int width, int height) {
  check_size(height, width);
  if (mask.size() != size_t(width) * size_t(height))
    throw std::invalid_argument(fmt::format("COCO RLE: a {} x {} (width x height) mask needs {} bytes, got {}", width,
                                            height, size_t(width) * size_t(height), mask.size()));
  CocoRle rle{height, width, {}};
  bool value = false;  // the first run counts zeros, even when there are none
  uint32_t run = 0;
  for (size_t x = 0; x < size_t(width); ++x)
    for (size_t y = 0; y < size_t(height); ++y) {
      const bool inside = mask[y * size_t(width) + x] != 0;
      if (inside != value) rle.counts.push_back(run), run = 0, value = inside;
      ++run;
    }
  rle.counts.push_back(run);
  return rle;
}

std::string rle_to_string(const CocoRle& rle) {
  std::string out;
  out.reserve(rle.counts.size() * 2);
  for (size_t i = 0; i < rle.counts.size(); ++i) {
    int64_t x = int64_t(rle.counts[i]);
    if (i > 2) x -= int64_t(rle.counts[i - 2]);
    bool more = true;
    while (more) {
      int64_t c = x & 0x1f;
      x >>= 5;  // arithmetic: a negative value ends in -1
      // Stop once what is left is the sign extension of this chunk's top bit.
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      out += char(c + 48);
    }
  }
  return out;
}

std::vector<uint32_t> rle_counts_from_string(std::string_view text) {
  std::vector<uint32_t> counts;
  size_t p = 0;
  while (p < text.size()) {
    const size_t start = p;
    int64_t x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p == text.size())
        throw std::invalid_argument(fmt::format("COCO RLE text ends inside count {} (from character {}): the text "
                                                "is cut short",
                                                counts.size(), start));
      const unsigned char ch = static_cast<unsigned char>(text[p]);
      if (ch < 48 || ch > 111)
        throw std::invalid_argument(fmt::format("COCO RLE text: character {} (code {}) at position {} is outside "
                                                "'0'..'o', the characters pycocotools writes",
                                                ch >= 32 && ch < 127 ? fmt::format("'{}'", char(ch)) : "?", int(ch),
                                                p));
      if (k == kMaxCharactersPerValue)
        throw std::invalid_argument(fmt::format("COCO RLE text: count {} (from character {}) is longer than {} "
                                                "characters, far beyond 32 bits",
                                                counts.size(), start, kMaxCharactersPerValue));
      const int64_t c = ch - 48;
      x |= (c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p, ++k;
      if (!more && (c & 0x10)) x |= int64_t(-1) << (5 * k);  // sign-extend the last chunk's top bit
    }
    if (counts.size() > 2) x += int64_t(counts[counts.size() - 2]);
    if (x < 0 || x > kMaxCount)
      throw std::invalid_argument(fmt::format("COCO RLE text: count {} (from character {}) comes out as {}, outside "
                                              "0..{}",
                                              counts.size(), start, x, kMaxCount));
    counts.push_back(uint32_t(x));
  }
  return counts;
}

CocoRle rle_from_json(const json& segmentation) {
  if (segmentation.is_array())
    throw std::invalid_argument("segmentation is a list (a polygon), not an RLE {\"size\": [h, w], \"counts\": ...}: "
                                "export masks as RLE");
  if (!segmentation.is_object())
    throw std::invalid_argument("segmentation must be an RLE object {\"size\": [h, w], \"counts\": ...}, got " +
                                describe(segmentation));
  const auto size = segmentation.find("size");
  if (size == segmentation.end()) throw std::invalid_argument("segmentation has no \"size\" ([height, width])");
  if (!size->is_array() || size->size() != 2)
    throw std::invalid_argument("segmentation \"size\" must be [height, width], got " + describe(*size));
  CocoRle rle{size_entry(*size, 0), size_entry(*size, 1), {}};

  const auto counts = segmentation.find("counts");
  if (counts == segmentation.end()) throw std::invalid_argument("segmentation has no \"counts\"");
  if (counts->is_string()) {
    try {
      rle.counts = rle_counts_from_string(counts->get_ref<const std::string&>());
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("segmentation \"counts\": ") + e.what());
    }
  } else if (counts->is_array()) {
    rle.counts.reserve(counts->size());
    for (size_t i = 0; i < counts->size(); ++i) {
      const json& c = (*counts)[i];
      if (!c.is_number_integer() || c.get<int64_t>() < 0 ||
          (c.is_number_unsigned() ? c.get<uint64_t>() > uint64_t(kMaxCount) : c.get<int64_t>() > kMaxCount))
        throw std::invalid_argument(
            fmt::format("segmentation \"counts\"[{}] must be an integer in 0..{}, got {}", i, kMaxCount, c.dump()));
      rle.counts.push_back(c.get<uint32_t>());
    }
  } else {
    throw std::invalid_argument("segmentation \"counts\" must be a string (compressed RLE) or a list of integers, got " +
                                describe(*counts));
  }
  try {
    check_total(rle);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("segmentation: ") + e.what());
  }
  return rle;
}

}  // namespace posefree
