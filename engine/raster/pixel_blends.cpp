#include "engine/raster/pixel_blends.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace splatrel {

PixelBlends walkPixelBlends(const std::vector<gpu::Splat2D>& splats, const std::vector<uint32_t>& lists,
                            const std::vector<glm::uvec2>& ranges, uint32_t tile, int width, int height,
                            const std::vector<uint32_t>& pixels, float minWeight) {
  if (tile == 0 || width <= 0 || height <= 0) throw std::invalid_argument("walkPixelBlends: empty image or tile");
  const uint32_t tilesX = (uint32_t(width) + tile - 1) / tile, tilesY = (uint32_t(height) + tile - 1) / tile;
  if (ranges.size() != size_t(tilesX) * tilesY)
    throw std::invalid_argument("walkPixelBlends: " + std::to_string(ranges.size()) + " tile ranges for " +
                                std::to_string(tilesX * tilesY) + " tiles");
  PixelBlends out;
  out.offsets.reserve(pixels.size() + 1);
  for (uint32_t p : pixels) {
    if (p >= uint32_t(width) * uint32_t(height))
      throw std::out_of_range("walkPixelBlends: pixel " + std::to_string(p) + " outside the image");
    const uint32_t x = p % uint32_t(width), y = p / uint32_t(width);
    const glm::uvec2 range = ranges[size_t(y / tile) * tilesX + x / tile];
    if (range.y > lists.size() || range.x > range.y) throw std::out_of_range("walkPixelBlends: a tile range past the lists");
    const float px = float(x) + 0.5f, py = float(y) + 0.5f;
    float T = 1.0f;
    for (uint32_t e = range.x; e < range.y; ++e) {
      const uint32_t g = lists[e];
      if (g >= splats.size()) throw std::out_of_range("walkPixelBlends: a list names Gaussian " + std::to_string(g));
      const gpu::Splat2D& s = splats[g];
      const float dx = s.xy_depth_opacity.x - px, dy = s.xy_depth_opacity.y - py;
      if (std::abs(dx) > s.conic_radius.w || std::abs(dy) > s.rgb.w) continue;
      const float power = -0.5f * (s.conic_radius.x * dx * dx + s.conic_radius.z * dy * dy) - s.conic_radius.y * dx * dy;
      const float alpha = std::min(gpu::ALPHA_MAX, s.xy_depth_opacity.w * std::exp(power));
      if (!(power <= 0.0f && alpha >= gpu::ALPHA_MIN)) continue;
      if (T * (1.0f - alpha) < gpu::T_MIN) break;
      const float w = alpha * T;
      if (w >= minWeight) {
        out.ids.push_back(g);
        out.weights.push_back(w);
      }
      T *= 1.0f - alpha;
    }
    out.offsets.push_back(uint32_t(out.ids.size()));
  }
  return out;
}

}  // namespace splatrel
