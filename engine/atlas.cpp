#include "engine/atlas.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace posefree {

AtlasGeometry plan_atlas(int tile_width, int tile_height, int capacity, int max_dimension) {
  if (tile_width <= 0 || tile_height <= 0 || capacity <= 0)
    throw std::invalid_argument("atlas: tile size and capacity must be positive (got " +
                                std::to_string(tile_width) + "x" + std::to_string(tile_height) +
                                ", capacity " + std::to_string(capacity) + ")");
  AtlasGeometry g;
  g.tile_width = tile_width;
  g.tile_height = tile_height;
  g.capacity = capacity;
  // Square in pixels: columns * w ~ rows * h.
  const double ideal = std::sqrt(double(capacity) * tile_height / tile_width);
  g.columns = std::max(1, std::min(capacity, int(std::ceil(ideal))));
  g.columns = std::min(g.columns, max_dimension / tile_width);
  if (g.columns < 1)
    throw std::invalid_argument("atlas: a tile of width " + std::to_string(tile_width) +
                                " exceeds the device's image size limit " +
                                std::to_string(max_dimension));
  g.rows = (capacity + g.columns - 1) / g.columns;
  if (g.rows * tile_height > max_dimension)
    throw std::invalid_argument(
        "atlas: " + std::to_string(capacity) + " tiles of " + std::to_string(tile_width) + "x" +
        std::to_string(tile_height) + " do not fit in the device's " + std::to_string(max_dimension) +
        "-pixel image limit: use a smaller batch or resolution");
  return g;
}

}  // namespace posefree
