#include "engine/train/densify.h"

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>

namespace splatrel::densify {

namespace {
float maxScale(const std::vector<float>& logScales, size_t i) {
  return std::exp(std::max({logScales[3 * i], logScales[3 * i + 1], logScales[3 * i + 2]}));
}
}  // namespace

size_t grow(GaussianModel& m, AdamOptimizer& adam, const std::vector<float>& gradAccum, const std::vector<uint32_t>& visibleCount,
            double gradThreshold, double splitScale, size_t cap, std::mt19937& rng) {
  const size_t n = m.count;
  auto& ls = m.group(ParamGroup::LogScales);
  std::vector<size_t> cand;
  std::vector<float> avg(n);
  for (size_t i = 0; i < n; ++i) {
    avg[i] = visibleCount[i] ? gradAccum[i] / float(visibleCount[i]) : 0.0f;
    if (avg[i] > gradThreshold) cand.push_back(i);
  }
  const size_t budget = cap > n ? cap - n : 0;
  if (cand.size() > budget) {  // the cap: keep the candidates with the largest gradients
    std::stable_sort(cand.begin(), cand.end(), [&](size_t a, size_t b) { return avg[a] > avg[b]; });
    cand.resize(budget);
    std::sort(cand.begin(), cand.end());
  }
  std::normal_distribution<float> nd(0.0f, 1.0f);
  for (size_t i : cand) {
    if (maxScale(ls, i) <= splitScale) {
      m.appendCopy(i);  // clone
      continue;
    }
    // split: two samples from the Gaussian, scales / 1.6
    const glm::mat3 R = rotationOfQuat(&m.group(ParamGroup::Quats)[4 * i]);
    glm::vec3 sc(std::exp(ls[3 * i]), std::exp(ls[3 * i + 1]), std::exp(ls[3 * i + 2]));
    glm::vec3 mean(m.group(ParamGroup::Means)[3 * i], m.group(ParamGroup::Means)[3 * i + 1], m.group(ParamGroup::Means)[3 * i + 2]);
    glm::vec3 o1 = R * (sc * glm::vec3(nd(rng), nd(rng), nd(rng)));
    glm::vec3 o2 = R * (sc * glm::vec3(nd(rng), nd(rng), nd(rng)));
    for (int k = 0; k < 3; ++k) ls[3 * i + k] -= std::log(1.6f);
    m.appendCopy(i);
    const size_t j = m.count - 1;
    auto& mv = m.group(ParamGroup::Means);
    for (int k = 0; k < 3; ++k) {
      mv[3 * i + k] = mean[k] + o1[k];
      mv[3 * j + k] = mean[k] + o2[k];
    }
  }
  adam.grow(m);
  return m.count - n;
}

size_t prune(GaussianModel& m, AdamOptimizer& adam, double minOpacity, double maxScaleBound) {
  const auto& op = m.group(ParamGroup::OpacityLogits);
  const auto& ls = m.group(ParamGroup::LogScales);
  std::vector<uint8_t> keep(m.count, 1);
  size_t kept = 0;
  for (size_t i = 0; i < m.count; ++i) {
    const double o = sigmoid(double(op[i]));
    if (o < minOpacity) keep[i] = 0;
    if (maxScale(ls, i) > maxScaleBound) keep[i] = 0;
    kept += keep[i];
  }
  if (kept == 0) keep.assign(m.count, 1);  // never prune everything
  const size_t before = m.count;
  GaussianModel shape = m;
  m.compact(keep);
  adam.compact(shape, keep);
  return before - m.count;
}

void reset(GaussianModel& m, AdamOptimizer& adam, double maxOpacity) {
  for (auto& o : m.group(ParamGroup::OpacityLogits)) o = std::min(o, float(logit(maxOpacity)));
  adam.resetGroup(ParamGroup::OpacityLogits);
}

}  // namespace splatrel::densify
