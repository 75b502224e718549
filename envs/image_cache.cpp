#include "envs/image_cache.h"

namespace posefree {

std::shared_ptr<const Image8> ImageCache::get(const std::filesystem::path& path, int channels) {
  const Key key{path, channels};
  if (auto it = images_.find(key); it != images_.end()) return it->second;
  auto image = std::make_shared<const Image8>(read_image(path, channels));
  bytes_ += image->pixels.size();
  images_[key] = image;
  order_.push_back(key);
  while (bytes_ > budget_ && order_.size() > 1) {  // never evict the image just decoded
    auto it = images_.find(order_.front());
    bytes_ -= it->second->pixels.size();
    images_.erase(it);
    order_.pop_front();
  }
  return image;
}

}  // namespace posefree
