#include "engine/raster/gaussian_model.h"

#include <cmath>
#include <stdexcept>

namespace splatrel {

const char* paramGroupName(ParamGroup g) {
  static const char* names[] = {"means", "log_scales", "quats", "opacity_logits", "sh", "features"};
  return names[int(g)];
}

size_t GaussianModel::width(ParamGroup g) const {
  switch (g) {
    case ParamGroup::Means:
      return 3;
    case ParamGroup::LogScales:
      return 3;
    case ParamGroup::Quats:
      return 4;
    case ParamGroup::OpacityLogits:
      return 1;
    case ParamGroup::ShCoeffs:
      return kShSlots * 3;
    case ParamGroup::Features:
      return featureChannels;
    default:
      return 0;
  }
}

void GaussianModel::resize(size_t n) {
  count = n;
  for (int g = 0; g < kParamGroups; ++g) data[g].resize(n * width(ParamGroup(g)), 0.0f);
}

void GaussianModel::compact(const std::vector<uint8_t>& keep) {
  size_t out = 0;
  for (size_t i = 0; i < count; ++i) {
    if (!keep[i]) continue;
    if (out != i)
      for (int g = 0; g < kParamGroups; ++g) {
        size_t w = width(ParamGroup(g));
        for (size_t k = 0; k < w; ++k) data[g][out * w + k] = data[g][i * w + k];
      }
    ++out;
  }
  resize(out);
}

void GaussianModel::appendCopy(size_t i) {
  for (int g = 0; g < kParamGroups; ++g) {
    size_t w = width(ParamGroup(g));
    auto& v = data[g];
    for (size_t k = 0; k < w; ++k) v.push_back(v[i * w + k]);
  }
  ++count;
}

void GaussianModel::checkFinite(const std::string& what) const {
  for (int g = 0; g < kParamGroups; ++g) {
    const auto& v = data[g];
    size_t w = width(ParamGroup(g));
    for (size_t k = 0; k < v.size(); ++k)
      if (!std::isfinite(v[k]))
        throw std::runtime_error(what + ": parameter '" + paramGroupName(ParamGroup(g)) + "' of Gaussian " + std::to_string(w ? k / w : 0) +
                                 " is not finite (" + std::to_string(v[k]) + ")");
  }
}

}  // namespace splatrel
