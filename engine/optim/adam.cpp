#include "engine/optim/adam.h"

#include <algorithm>
#include <cmath>
#include <thread>

namespace splatrel {

AdamOptimizer::AdamOptimizer(const LearningRates& lr, double extent, int totalSteps)
    : lr_(lr), extent_(extent), total_(std::max(1, totalSteps)) {}

double AdamOptimizer::lr(ParamGroup g, int step, bool shRest) const {
  switch (g) {
    case ParamGroup::Means: {
      double t = std::clamp(double(step) / double(total_), 0.0, 1.0);
      return extent_ * std::exp((1 - t) * std::log(lr_.meansInit) + t * std::log(lr_.meansFinal));
    }
    case ParamGroup::LogScales: return lr_.scales;
    case ParamGroup::Quats: return lr_.quats;
    case ParamGroup::OpacityLogits: return lr_.opacity;
    case ParamGroup::ShCoeffs: return shRest ? lr_.shRest : lr_.shDc;
    case ParamGroup::Features: return lr_.features;
    default: return 0;
  }
}

void AdamOptimizer::step(GaussianModel& model, const GaussianModel& grads, int step) {
  constexpr double b1 = 0.9, b2 = 0.999, eps = 1e-15;
  const double c1 = 1 - std::pow(b1, step + 1), c2 = 1 - std::pow(b2, step + 1);
  for (int gi = 0; gi < kParamGroups; ++gi) {
    ParamGroup g = ParamGroup(gi);
    auto& p = model.data[gi];
    const auto& gr = grads.data[gi];
    auto& m = m_[gi][0];
    auto& v = m_[gi][1];
    m.resize(p.size(), 0.0f);
    v.resize(p.size(), 0.0f);
    const size_t w = model.width(g);
    const double lrMain = lr(g, step), lrRest = lr(g, step, true);
    // Element-wise, so splitting the range over threads leaves the result bit-identical.
    auto update = [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i) {
        double gv = gr[i];
        if (gv == 0.0 && m[i] == 0.0f && v[i] == 0.0f) continue;  // untouched entries (e.g. SH above the degree)
        double mi = b1 * m[i] + (1 - b1) * gv;
        double vi = b2 * v[i] + (1 - b2) * gv * gv;
        m[i] = float(mi);
        v[i] = float(vi);
        double rate = (g == ParamGroup::ShCoeffs && (i % w) >= 3) ? lrRest : lrMain;
        p[i] = float(p[i] - rate * (mi / c1) / (std::sqrt(vi / c2) + eps));
      }
    };
    const size_t half = p.size() / 2;
    if (p.size() > 65536) {
      std::thread t(update, half, p.size());
      update(0, half);
      t.join();
    } else {
      update(0, p.size());
    }
  }
}

void AdamOptimizer::compact(const GaussianModel& shape, const std::vector<uint8_t>& keep) {
  for (int gi = 0; gi < kParamGroups; ++gi) {
    const size_t w = shape.width(ParamGroup(gi));
    for (auto& arr : m_[gi]) {
      if (arr.empty()) continue;
      size_t out = 0;
      for (size_t i = 0; i < keep.size(); ++i)
        if (keep[i]) {
          for (size_t k = 0; k < w; ++k) arr[out * w + k] = arr[i * w + k];
          ++out;
        }
      arr.resize(out * w);
    }
  }
}

void AdamOptimizer::grow(const GaussianModel& model) {
  for (int gi = 0; gi < kParamGroups; ++gi)
    for (auto& arr : m_[gi])
      if (!arr.empty()) arr.resize(model.data[gi].size(), 0.0f);
}

void AdamOptimizer::resetGroup(ParamGroup g) {
  for (auto& arr : m_[int(g)]) std::fill(arr.begin(), arr.end(), 0.0f);
}

}  // namespace splatrel
