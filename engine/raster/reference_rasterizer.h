#pragma once
// The double-precision CPU rasterizer the device forward and backward are tested against.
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

// One Gaussian projected by the reference's rules (double precision, independent of the shaders); visible: not culled.
struct RefSplat {
  bool visible = false;
  double x = 0, y = 0, depth = 0, opacity = 0, A = 0, B = 0, C = 0;  // mean (pixels), view depth, conic A, B, C
  glm::dvec3 cov{0.0};                                               // the 2D covariance a, b, c (low-pass included) the conic inverts
  double sigmaRadius = 0;  // 3 sqrt(largest eigenvalue of cov), before the ceil of the 3-sigma radius
  glm::dvec3 rgb{0.0};
  double extX = 0, extY = 0;  // support box half-extents (pixels)
};
// The projection of Gaussian g: EWA with the Jacobian clamp and low-pass, near cull, support box, SH color. A culled
// splat keeps what was computed before its cull (depth past the near plane, then mean, conic, cov and opacity, then
// the support box), rgb is set only when visible.
RefSplat referenceProject(const Camera& cam, const ReferenceParams& p, size_t g, int shDegree);

// Plain per-pixel renderer with the same rules as the device rasterizer (projection, 3-sigma tile rectangles,
// depth order, alpha cut-offs and early stop), written for clarity: every pixel loops over every Gaussian.
ReferenceImage referenceRender(const Camera& cam, const ReferenceParams& p, int shDegree, const glm::dvec3& background);

}  // namespace splatrel
