#include "engine/train/filter3d.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace splatrel::filter3d {

std::vector<float> sizes(const GaussianModel& m, const std::vector<View>& views) {
  const auto& mv = m.group(ParamGroup::Means);
  std::vector<double> nearest(m.count, std::numeric_limits<double>::infinity());
  double focal = 0;
  for (const View& v : views) {
    const Camera& c = v.camera;
    focal = std::max(focal, double(std::max(c.fx, c.fy)));
    const glm::mat4& V = c.viewmat;
    for (size_t i = 0; i < m.count; ++i) {
      const glm::vec3 p = glm::vec3(V * glm::vec4(mv[3 * i], mv[3 * i + 1], mv[3 * i + 2], 1.0f));
      if (!(p.z > 0.2f)) continue;
      const double x = c.fx * p.x / p.z + c.cx, y = c.fy * p.y / p.z + c.cy;
      if (x < -0.15 * c.width || x > 1.15 * c.width || y < -0.15 * c.height || y > 1.15 * c.height) continue;
      nearest[i] = std::min(nearest[i], double(p.z));
    }
  }
  double farthest = 0;
  for (double d : nearest)
    if (std::isfinite(d)) farthest = std::max(farthest, d);
  std::vector<float> out(m.count, 0.0f);
  if (focal <= 0) return out;
  for (size_t i = 0; i < m.count; ++i) out[i] = float(std::sqrt(0.2) * (std::isfinite(nearest[i]) ? nearest[i] : farthest) / focal);
  return out;
}

void apply(const GaussianModel& raw, const std::vector<float>& size, std::vector<float>& logScales, std::vector<float>& opacityLogits) {
  const auto& ls = raw.group(ParamGroup::LogScales);
  const auto& op = raw.group(ParamGroup::OpacityLogits);
  logScales.resize(ls.size());
  opacityLogits.resize(op.size());
  for (size_t i = 0; i < raw.count; ++i) {
    const double f2 = double(size[i]) * size[i];
    double logP = 0;
    for (int k = 0; k < 3; ++k) {
      const double s2 = std::exp(2.0 * ls[3 * i + k]);
      logScales[3 * i + k] = float(0.5 * std::log(s2 + f2));
      logP += 0.5 * std::log(s2 / (s2 + f2));
    }
    // logit(sigmoid(l) P) = log P - log(e^-l + 1 - P): no probability near 1 is formed
    const double l = op[i];
    opacityLogits[i] = float(logP - std::log(std::exp(-l) + -std::expm1(logP)));
  }
}

void backward(const GaussianModel& raw, const std::vector<float>& size, const std::vector<float>& filteredLogits, GaussianModel& grads) {
  const auto& ls = raw.group(ParamGroup::LogScales);
  const auto& op = raw.group(ParamGroup::OpacityLogits);
  auto& gls = grads.group(ParamGroup::LogScales);
  auto& gop = grads.group(ParamGroup::OpacityLogits);
  for (size_t i = 0; i < raw.count; ++i) {
    const double f2 = double(size[i]) * size[i];
    const double oneMinusSig = 1.0 / (1.0 + std::exp(double(op[i])));
    const double gl = gop[i];                                                     // dL / d(filtered logit)
    const double perOneMinus = gl * (1.0 + std::exp(double(filteredLogits[i])));  // gl / (1 - filtered opacity)
    for (int k = 0; k < 3; ++k) {
      const double s2 = std::exp(2.0 * ls[3 * i + k]), r = s2 / (s2 + f2);
      gls[3 * i + k] = float(gls[3 * i + k] * r + perOneMinus * (1 - r));
    }
    gop[i] = float(perOneMinus * oneMinusSig);
  }
}

GaussianModel baked(const GaussianModel& raw, const std::vector<float>& size) {
  GaussianModel m = raw;
  apply(raw, size, m.group(ParamGroup::LogScales), m.group(ParamGroup::OpacityLogits));
  return m;
}

}  // namespace splatrel::filter3d
