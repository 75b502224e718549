// Where each hypothesis of a batch is drawn: one tile per hypothesis in one large image.
//
// Why an atlas and not one image layer per hypothesis: llvmpipe bins and rasterises per 64x64
// screen tile and spreads those tiles over its threads, so a big image keeps every core busy,
// while hundreds of small layers do not (docs/engine.md has the measurement).
#pragma once

#include <glm/glm.hpp>

namespace posefree {

struct AtlasGeometry {
  int tile_width = 0, tile_height = 0;  // pixels of one hypothesis' raster
  int capacity = 0;                     // tiles (hypotheses per submission)
  int columns = 0, rows = 0;            // tile grid
  int width() const { return columns * tile_width; }
  int height() const { return rows * tile_height; }

  // Top-left pixel of tile i (row-major in the grid).
  glm::ivec2 tile_origin(int i) const {
    return {(i % columns) * tile_width, (i / columns) * tile_height};
  }
  // Pixels a draw of the first `count` tiles touches: full rows of tiles, then a partial row.
  glm::ivec2 used_extent(int count) const {
    const int used_rows = (count + columns - 1) / columns;
    return {(count < columns ? count : columns) * tile_width, used_rows * tile_height};
  }
};

// A near-square grid for `capacity` tiles of tile_width x tile_height that fits within
// max_dimension pixels on each side. Throws std::invalid_argument naming the sizes if it cannot.
AtlasGeometry plan_atlas(int tile_width, int tile_height, int capacity, int max_dimension);

}  // namespace posefree
