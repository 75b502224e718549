#include "tools/refine_batches.h"

#include <algorithm>

namespace posefree::cli {

namespace {

bool starts_image(std::span<const EpisodeStart> starts, size_t i) {
  return i == 0 || starts[i].annotation->scene_id != starts[i - 1].annotation->scene_id ||
         starts[i].annotation->im_id != starts[i - 1].annotation->im_id;
}

}  // namespace

std::vector<RefineBatch> refine_batches(std::span<const EpisodeStart> starts, size_t images, int ranks) {
  ranks = std::max(1, ranks);
  std::vector<size_t> image_begins;  // where each image's starts begin
  for (size_t i = 0; i < starts.size(); ++i)
    if (starts_image(starts, i)) image_begins.push_back(i);
  const size_t n = image_begins.size();
  std::vector<RefineBatch> out;
  for (int r = 0; r < ranks; ++r) {
    // Rank r's images: [r n / ranks, (r + 1) n / ranks).
    const size_t first = n * size_t(r) / size_t(ranks), last = n * size_t(r + 1) / size_t(ranks);
    const size_t per_batch = images > 0 ? images : last - first;
    for (size_t b = first; b < last; b += per_batch) {
      const size_t end_image = std::min(last, b + per_batch);
      const size_t begin = image_begins[b], end = end_image < n ? image_begins[end_image] : starts.size();
      out.push_back({starts.subspan(begin, end - begin), r});
    }
  }
  return out;
}

}  // namespace posefree::cli
