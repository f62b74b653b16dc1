#pragma once
#include <array>
#include <vector>

#include <glm/glm.hpp>

#include "engine/raster/camera.h"
#include "engine/raster/gaussian_model.h"

namespace splatrel {

// Parameters in double precision for the reference renderer and finite differences.
struct ReferenceParams {
  size_t count = 0;
  uint32_t featureChannels = 0;
  std::array<std::vector<double>, kParamGroups> data;
  static ReferenceParams fromModel(const GaussianModel& m);
};

// Output of the reference renderer, pixel-major.
struct ReferenceImage {
  std::vector<double> rgb;       // 3 per pixel, background included
  std::vector<double> alpha;     // 1 - T
  std::vector<double> depth;     // expected depth sum w_i z_i
  std::vector<double> features;  // C per pixel
};

// Plain per-pixel renderer with the same rules as the device rasterizer (projection, 3-sigma tile rectangles,
// depth order, alpha cut-offs and early stop), written for clarity: every pixel loops over every Gaussian.
ReferenceImage referenceRender(const Camera& cam, const ReferenceParams& p, int shDegree, const glm::dvec3& background);

}  // namespace splatrel
