// Decoded dataset images kept in memory: an episode reset needs its observed image (and maybe a
// mask file) again and again, and decoding a 640x480 PNG costs about as much as a whole batched
// render step. Oldest entries are dropped first once the byte budget is exceeded.
#pragma once

#include <cstddef>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>

#include "engine/image_io.h"

namespace posefree {

class ImageCache {
 public:
  explicit ImageCache(size_t budget_bytes = size_t(2) << 30) : budget_(budget_bytes) {}

  // The image at `path` with `channels` channels (3 RGB, 1 gray), decoded once. Throws
  // ImageError naming the file when it cannot be read.
  std::shared_ptr<const Image8> get(const std::filesystem::path& path, int channels);

  size_t bytes() const { return bytes_; }

 private:
  using Key = std::pair<std::filesystem::path, int>;
  size_t budget_;
  size_t bytes_ = 0;
  std::map<Key, std::shared_ptr<const Image8>> images_;
  std::deque<Key> order_;  // insertion order, for eviction
};

}  // namespace posefree
