#pragma once
// Which Gaussians a pixel blended in a forward, and with what weights: for losses on a few pixels whose per-Gaussian
// values are computed per pixel (a query-conditioned head), where a render of every pixel would be wasted.
#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

#include "engine/raster/raster_layout.h"

namespace splatrel {

// Per asked pixel (in the order asked), the Gaussians it blended front to back and their weights w = alpha T: a
// rendered channel of the pixel is sum_j w_j value(id_j). Entries [offsets[k], offsets[k + 1]) belong to pixel k.
struct PixelBlends {
  std::vector<uint32_t> offsets{0};
  std::vector<uint32_t> ids;
  std::vector<float> weights;
  size_t pixels() const { return offsets.size() - 1; }
};

// The blends of `pixels` (row-major indices into a width-pixel-wide image) from a forward's projected splats and its
// tile lists (Gaussian ids in blending order per `tile` x `tile` tile, `ranges` row-major over the tiles), with the
// kernels' blend rule (shaders/blend.glsl). Weights below minWeight are left out (the walk goes on past them).
PixelBlends walkPixelBlends(const std::vector<gpu::Splat2D>& splats, const std::vector<uint32_t>& lists,
                            const std::vector<glm::uvec2>& ranges, uint32_t tile, int width, int height,
                            const std::vector<uint32_t>& pixels, float minWeight = 0.0f);

}  // namespace splatrel
