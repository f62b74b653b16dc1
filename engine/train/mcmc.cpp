#include "engine/train/mcmc.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

namespace splatrel::mcmc {

namespace {
constexpr int kMaxCopies = 51;

// n indices drawn with replacement, each with probability proportional to weight (cumulative sums in double: the
// same draws for the same weights).
std::vector<size_t> drawByWeight(const std::vector<double>& weight, size_t n, std::mt19937& rng) {
  std::vector<double> cum(weight.size());
  double s = 0;
  for (size_t i = 0; i < weight.size(); ++i) cum[i] = (s += weight[i]);
  std::vector<size_t> out;
  if (s <= 0 || weight.empty()) return out;
  std::uniform_real_distribution<double> u(0.0, s);
  out.reserve(n);
  for (size_t k = 0; k < n; ++k) {
    const size_t i = size_t(std::upper_bound(cum.begin(), cum.end(), u(rng)) - cum.begin());
    out.push_back(std::min(i, weight.size() - 1));
  }
  return out;
}

// The drawn Gaussians take their relocated opacity and scale (each counted with its copies: `extra` more).
void relocateDrawn(GaussianModel& m, const std::map<size_t, int>& extra, float minOpacity) {
  auto& op = m.group(ParamGroup::OpacityLogits);
  auto& ls = m.group(ParamGroup::LogScales);
  for (const auto& [i, more] : extra) {
    const Relocation r = relocation(sigmoid(op[i]), std::min(kMaxCopies, more + 1));
    op[i] = logit(std::clamp(r.opacity, minOpacity, 1.0f - 1e-7f));
    for (int k = 0; k < 3; ++k) ls[3 * i + k] += std::log(r.scaleFactor);
  }
}

void zeroMoments(AdamMoments& moments, const GaussianModel& m, size_t i) {
  for (int g = 0; g < kParamGroups; ++g) {
    const size_t w = m.width(ParamGroup(g));
    for (auto& v : moments[size_t(g)])
      if (v.size() >= (i + 1) * w) std::fill(v.begin() + long(i * w), v.begin() + long((i + 1) * w), 0.0f);
  }
}

void copyGaussian(GaussianModel& m, size_t from, size_t to) {
  for (int g = 0; g < kParamGroups; ++g) {
    const size_t w = m.width(ParamGroup(g));
    auto& d = m.data[size_t(g)];
    std::copy(d.begin() + long(from * w), d.begin() + long((from + 1) * w), d.begin() + long(to * w));
  }
}
}  // namespace

Relocation relocation(float opacity, int copies) {
  static const auto binom = [] {
    std::vector<double> b(size_t(kMaxCopies) * kMaxCopies, 0.0);
    for (int n = 0; n < kMaxCopies; ++n) {
      b[size_t(n) * kMaxCopies] = 1;
      for (int k = 1; k <= n; ++k)
        b[size_t(n) * kMaxCopies + size_t(k)] =
            b[size_t(n - 1) * kMaxCopies + size_t(k - 1)] + (k < n ? b[size_t(n - 1) * kMaxCopies + size_t(k)] : 0);
    }
    return b;
  }();
  const int n = std::clamp(copies, 1, kMaxCopies);
  Relocation r;
  r.opacity = float(1.0 - std::pow(1.0 - double(opacity), 1.0 / n));
  double denom = 0;
  for (int i = 1; i <= n; ++i)
    for (int k = 0; k <= i - 1; ++k)
      denom += binom[size_t(i - 1) * kMaxCopies + size_t(k)] * ((k % 2 ? -1.0 : 1.0) / std::sqrt(double(k + 1))) *
               std::pow(double(r.opacity), k + 1);
  r.scaleFactor = denom > 0 ? float(double(opacity) / denom) : 1.0f;
  return r;
}

size_t relocateDead(GaussianModel& m, AdamMoments& moments, float minOpacity, std::mt19937& rng) {
  const auto& op = m.group(ParamGroup::OpacityLogits);
  std::vector<size_t> dead, alive;
  std::vector<double> weight;
  for (size_t i = 0; i < m.count; ++i) {
    const float o = sigmoid(op[i]);
    if (o <= minOpacity) dead.push_back(i);
    else alive.push_back(i), weight.push_back(o);
  }
  if (dead.empty() || alive.empty()) return 0;
  std::vector<size_t> drawn = drawByWeight(weight, dead.size(), rng);
  std::map<size_t, int> extra;
  for (size_t& d : drawn) ++extra[d = alive[d]];
  relocateDrawn(m, extra, minOpacity);
  for (size_t k = 0; k < dead.size(); ++k) {
    copyGaussian(m, drawn[k], dead[k]);
    zeroMoments(moments, m, dead[k]);
  }
  for (const auto& e : extra) zeroMoments(moments, m, e.first);
  return dead.size();
}

size_t addByOpacity(GaussianModel& m, AdamMoments& moments, size_t cap, double growth, float minOpacity, std::mt19937& rng) {
  const size_t n = m.count, target = std::min(cap, size_t(double(n) * (1.0 + growth)));
  if (target <= n) return 0;
  const auto& op = m.group(ParamGroup::OpacityLogits);
  std::vector<double> weight(n);
  for (size_t i = 0; i < n; ++i) weight[i] = sigmoid(op[i]);
  const std::vector<size_t> drawn = drawByWeight(weight, target - n, rng);
  if (drawn.empty()) return 0;
  std::map<size_t, int> extra;
  for (size_t d : drawn) ++extra[d];
  relocateDrawn(m, extra, minOpacity);
  for (size_t d : drawn) m.appendCopy(d);
  for (int g = 0; g < kParamGroups; ++g)
    for (auto& v : moments[size_t(g)])
      if (!v.empty()) v.resize(m.data[size_t(g)].size(), 0.0f);
  return drawn.size();
}

void perturbPositions(GaussianModel& m, double scale, std::mt19937& rng) {
  auto& mv = m.group(ParamGroup::Means);
  const auto& ls = m.group(ParamGroup::LogScales);
  const auto& q = m.group(ParamGroup::Quats);
  const auto& op = m.group(ParamGroup::OpacityLogits);
  std::normal_distribution<float> nd(0.0f, 1.0f);
  for (size_t i = 0; i < m.count; ++i) {
    const float o = sigmoid(op[i]);
    const float gate = 1.0f / (1.0f + std::exp(-100.0f * ((1.0f - o) - 0.995f)));
    if (gate < 1e-6f) continue;  // opacity above ~0.14: no noise worth drawing (and the host pass stays cheap)
    const glm::vec3 z(nd(rng), nd(rng), nd(rng));
    const glm::mat3 R = rotationOfQuat(&q[4 * i]);
    const glm::vec3 s2(std::exp(2 * ls[3 * i]), std::exp(2 * ls[3 * i + 1]), std::exp(2 * ls[3 * i + 2]));
    const glm::vec3 d = R * (s2 * (glm::transpose(R) * (z * float(gate * scale))));
    for (int k = 0; k < 3; ++k) mv[3 * i + k] += d[k];
  }
}

double addRegularization(const GaussianModel& m, double opacityWeight, double scaleWeight, GaussianModel& grads) {
  if (m.count == 0) return 0;
  const auto& op = m.group(ParamGroup::OpacityLogits);
  const auto& ls = m.group(ParamGroup::LogScales);
  auto& gop = grads.group(ParamGroup::OpacityLogits);
  auto& gls = grads.group(ParamGroup::LogScales);
  const double n = double(m.count);
  double sumO = 0, sumS = 0;
  for (size_t i = 0; i < m.count; ++i) {
    const double o = sigmoid(double(op[i]));
    sumO += o;
    gop[i] += float(opacityWeight / n * o * (1 - o));
    for (int k = 0; k < 3; ++k) {
      const double s = std::exp(double(ls[3 * i + k]));
      sumS += s;
      gls[3 * i + k] += float(scaleWeight / (3 * n) * s);
    }
  }
  return opacityWeight * sumO / n + scaleWeight * sumS / (3 * n);
}

}  // namespace splatrel::mcmc
