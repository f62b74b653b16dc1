#include "engine/raster/sh_gradients.h"

#include "engine/raster/gaussian_model.h"
#include "engine/raster/sh_basis.h"

namespace splatrel {

void ShGradientRows::row(size_t g, float* out) const {
  float Y[16];
  shBasis(dir[3 * g], dir[3 * g + 1], dir[3 * g + 2], degree, Y);
  const float* d = &rgb[3 * g];
  for (uint32_t k = 0; k < GaussianModel::kShSlots; ++k)
    for (int j = 0; j < 3; ++j) out[3 * k + j] = Y[k] * d[j];
}

}  // namespace splatrel
