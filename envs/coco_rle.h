// COCO run-length encoded masks, bit-exact with pycocotools (maskApi.c), which is how COCO and
// BOP detections files (envs/detections.h) store a detection's segmentation.
//
// The runs go over the mask in column-major order (pixel (x, y) of an h-row mask is run index
// x * h + y) and alternate between 0 and 1, starting with a 0-run that is empty when pixel (0, 0)
// is inside. Example: h = 3, w = 2, columns (0, 1, 1) and (1, 0, 0) have counts [1, 3, 2].
//
// JSON holds counts in one of two forms: uncompressed, a list of the counts themselves (COCO's
// iscrowd annotations), or compressed, pycocotools' rleToString text (what mask R-CNN exports,
// CNOS and the BOP 2022-2024 default detections write). The compressed form stores count i > 2 as
// its difference to count i - 2, 5 bits a character, low bits first.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace posefree {

struct CocoRle {
  int height = 0, width = 0;     // COCO's "size": [height, width]
  std::vector<uint32_t> counts;  // run lengths, 0-run first; they add up to height * width
};

// The mask as height * width row-major bytes, 255 inside, 0 outside. Throws std::invalid_argument
// when the size is not positive or the counts do not add up to height * width.
std::vector<uint8_t> decode_rle(const CocoRle& rle);

// The runs of `mask`, width * height row-major bytes, nonzero inside (as pycocotools' encode of
// the same mask). Throws std::invalid_argument for a non-positive size or a mask of another size.
CocoRle encode_rle(std::span<const uint8_t> mask, int width, int height);

// pycocotools' compressed text of the counts (rleToString); the size is not part of it.
std::string rle_to_string(const CocoRle& rle);

// The counts of a compressed text (rleFrString). Throws std::invalid_argument for a character
// outside '0'..'o' (48..111), a text that ends inside a value, and a count that comes out negative
// or beyond 32 bits; whether the counts fit a size is for the caller (decode_rle checks).
std::vector<uint32_t> rle_counts_from_string(std::string_view text);

// A JSON segmentation {"size": [h, w], "counts": [...] or "..."}: either form of the counts,
// checked to add up to h * w. Throws std::invalid_argument naming what is wrong (a missing or
// malformed size, counts of the wrong type, a negative count, a polygon instead of an RLE).
CocoRle rle_from_json(const nlohmann::json& segmentation);

}  // namespace posefree
