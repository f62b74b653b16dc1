#include "engine/optim/adam.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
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
    case ParamGroup::LogScales:
      return lr_.scales;
    case ParamGroup::Quats:
      return lr_.quats;
    case ParamGroup::OpacityLogits:
      return lr_.opacity;
    case ParamGroup::ShCoeffs:
      return shRest ? lr_.shRest : lr_.shDc;
    case ParamGroup::Features:
      return lr_.features;
    default:
      return 0;
  }
}

namespace {
// One Adam update of n consecutive entries at one learning rate. Float and branch-free so the compiler vectorizes
// it (the update runs on the host every step over ~60 values per Gaussian); an entry with zero gradient and zero
// moments (SH above the active degree) gets a zero step, as in gsplat's float Adam.
void adamSpan(float* p, const float* g, float* m, float* v, size_t n, float rate, float c1, float c2) {
  constexpr float b1 = 0.9f, b2 = 0.999f, eps = 1e-15f;
  const float ic1 = 1.0f / c1, ic2 = 1.0f / c2;
  for (size_t i = 0; i < n; ++i) {
    const float gv = g[i];
    const float mi = b1 * m[i] + (1 - b1) * gv;
    const float vi = b2 * v[i] + (1 - b2) * gv * gv;
    m[i] = mi;
    v[i] = vi;
    p[i] -= rate * (mi * ic1) / (std::sqrt(vi * ic2) + eps);
  }
}
}  // namespace

void AdamOptimizer::step(GaussianModel& model, const GaussianModel& grads, int step, uint32_t skip, const ShGradientRows* sh) {
  const float c1 = float(1 - std::pow(0.9, step + 1)), c2 = float(1 - std::pow(0.999, step + 1));
  // Every group's gradient checked before any moves: a refused step leaves the model and the moments as they were.
  for (int gi = 0; gi < kParamGroups; ++gi) {
    if (frozen_[size_t(gi)] || (skip >> gi & 1u)) continue;
    const ParamGroup g = ParamGroup(gi);
    const size_t w = model.width(g), n = model.data[gi].size();
    if (g == ParamGroup::ShCoeffs && sh) {
      if (sh->count() != (w ? n / w : 0) || sh->dir.size() != sh->rgb.size())
        throw std::logic_error("Adam: the SH gradient rows are of another model");
    } else if (grads.data[gi].size() != n) {
      throw std::logic_error(std::string("Adam: the ") + paramGroupName(g) + " gradients are of another model");
    }
  }
  for (int gi = 0; gi < kParamGroups; ++gi) {
    ParamGroup g = ParamGroup(gi);
    auto& p = model.data[gi];
    const auto& gr = grads.data[gi];
    auto& m = m_[gi][0];
    auto& v = m_[gi][1];
    m.resize(p.size(), 0.0f);
    v.resize(p.size(), 0.0f);
    if (frozen_[size_t(gi)] || (skip >> gi & 1u)) continue;
    const size_t w = model.width(g);
    const size_t rows = w ? p.size() / w : 0;
    const bool shRows = g == ParamGroup::ShCoeffs && sh;
    const float lrMain = float(lr(g, step)), lrRest = float(lr(g, step, true));
    // Rows [begin, end) of the group; element-wise, so splitting the rows over threads leaves the bits unchanged.
    auto update = [&](size_t begin, size_t end) {
      if (g != ParamGroup::ShCoeffs) {
        adamSpan(p.data() + begin * w, gr.data() + begin * w, m.data() + begin * w, v.data() + begin * w, (end - begin) * w, lrMain, c1,
                 c2);
        return;
      }
      // SH rows expanded a block at a time: read back right after they are written, a row's vector loads wait on
      // its scalar stores (measured 3x slower than reading the expanded array).
      constexpr size_t kBlock = 64;
      float block[kBlock * GaussianModel::kShSlots * 3];  // on the stack: no allocation per step and thread
      for (size_t b = begin; b < end; b += kBlock) {
        const size_t e = std::min(end, b + kBlock);
        if (shRows)
          for (size_t r = b; r < e; ++r) sh->row(r, &block[(r - b) * w]);
        const float* src = shRows ? block : gr.data() + b * w;  // (the SH group of `grads` may be empty)
        for (size_t r = b; r < e; ++r) {                        // SH: DC at lrMain, the rest at lrRest
          const size_t o = r * w;
          const float* gv = src + (r - b) * w;
          adamSpan(&p[o], gv, &m[o], &v[o], 3, lrMain, c1, c2);
          adamSpan(&p[o + 3], gv + 3, &m[o + 3], &v[o + 3], w - 3, lrRest, c1, c2);
        }
      }
    };
    if (p.size() > 65536) {
      std::thread t(update, rows / 2, rows);
      update(0, rows / 2);
      t.join();
    } else {
      update(0, rows);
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
