#include "engine/optim/image_loss.h"

#include <algorithm>
#include <array>
#include <barrier>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace splatrel {

namespace {
constexpr int kWin = 11, kHalf = 5;
constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;
// Planes per channel: the five horizontally blurred maps (x, y, x^2, y^2, xy), reused for the three of the
// backward, and the three gradient maps.
constexpr int kPlanes = 8;

const std::array<float, kWin>& window() {
  static const std::array<float, kWin> w = [] {
    double g[kWin], s = 0;
    for (int i = 0; i < kWin; ++i) s += g[i] = std::exp(-double((i - kHalf) * (i - kHalf)) / (2 * 1.5 * 1.5));
    std::array<float, kWin> f;
    for (int i = 0; i < kWin; ++i) f[i] = float(g[i] / s);
    return f;
  }();
  return w;
}

// Horizontal pass of the separable Gaussian blur with zero padding over one row: interior pixels take all 11 taps
// without bounds checks, so the compiler vectorizes it. The kernel is symmetric: the blur is its own adjoint.
void blurRow(const float* r, float* t, int W) {
  const auto& g = window();
  auto edge = [&](int x) {
    float s = 0;
    for (int k = -kHalf; k <= kHalf; ++k) {
      const int xx = x + k;
      if (xx >= 0 && xx < W) s += g[k + kHalf] * r[xx];
    }
    return s;
  };
  const int x0 = std::min(kHalf, W), x1 = std::max(x0, W - kHalf);
  for (int x = 0; x < x0; ++x) t[x] = edge(x);
  for (int x = x0; x < x1; ++x) {
    float s = 0;
    for (int k = 0; k < kWin; ++k) s += g[k] * r[x - kHalf + k];
    t[x] = s;
  }
  for (int x = x1; x < W; ++x) t[x] = edge(x);
}

// Vertical pass for output row y from the horizontally blurred plane t, into o (W floats).
void blurColumn(const float* t, float* o, int y, int W, int H) {
  const auto& g = window();
  std::fill(o, o + W, 0.0f);
  for (int k = -kHalf; k <= kHalf; ++k) {
    const int yy = y + k;
    if (yy < 0 || yy >= H) continue;
    const float gk = g[k + kHalf];
    const float* tr = t + size_t(yy) * W;
    for (int x = 0; x < W; ++x) o[x] += gk * tr[x];
  }
}

// Rows [begin, end) of the work items (channel * H + row) of thread `t` of `n`.
std::pair<int, int> share(int items, int t, int n) { return {int(int64_t(items) * t / n), int(int64_t(items) * (t + 1) / n)}; }
}  // namespace

double LossValue::psnr() const { return mse > 0 ? -10.0 * std::log10(mse) : 99.0; }

double ssim(const std::vector<float>& render, const std::vector<float>& target, int W, int H, std::vector<float>* grad,
            SsimScratch* scratch) {
  const size_t P = size_t(W) * H;
  if (render.size() != P * 3 || target.size() != P * 3) throw std::runtime_error("ssim: image sizes differ");
  if (grad) grad->resize(P * 3);
  SsimScratch local;
  SsimScratch& s = scratch ? *scratch : local;
  s.planes.resize(P * 3 * kPlanes);  // only grows: a fit reuses it every step
  s.rowSums.resize(size_t(3) * H);
  const double invN = 1.0 / double(P * 3);
  auto plane = [&](int c, int k) { return s.planes.data() + (size_t(c) * kPlanes + k) * P; };
  const int items = 3 * H;
  // Rows are independent within each of the four passes, so the split over threads leaves every value as it is.
  const int threads = P < 16384 ? 1 : int(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
  std::barrier sync(threads);
  auto work = [&](int t) {
    const auto [b, e] = share(items, t, threads);
    std::vector<float> rows(size_t(W) * 5);
    std::vector<double> rowS(W);
    float* r[5];
    for (int k = 0; k < 5; ++k) r[k] = rows.data() + size_t(k) * W;
    // 1: the five maps of each row, blurred horizontally.
    for (int it = b; it < e; ++it) {
      const int c = it / H, y = it % H;
      for (int x = 0; x < W; ++x) {
        const size_t p = size_t(y) * W + x;
        const float a = render[p * 3 + c], v = target[p * 3 + c];
        r[0][x] = a;
        r[1][x] = v;
        r[2][x] = a * a;
        r[3][x] = v * v;
        r[4][x] = a * v;
      }
      for (int k = 0; k < 5; ++k) blurRow(r[k], plane(c, k) + size_t(y) * W, W);
    }
    sync.arrive_and_wait();
    // 2: vertically, then each pixel's SSIM and its derivatives by the blurred maps mu_x, E[x^2], E[xy].
    for (int it = b; it < e; ++it) {
      const int c = it / H, y = it % H;
      for (int k = 0; k < 5; ++k) blurColumn(plane(c, k), r[k], y, W, H);
      float *gm = plane(c, 5) + size_t(y) * W, *gexx = plane(c, 6) + size_t(y) * W, *gexy = plane(c, 7) + size_t(y) * W;
      // Each pixel's SSIM into a row, summed after: a running sum in the loop would keep it from vectorizing.
      auto terms = [&](int x, double& A1, double& A2, double& B1, double& B2) {
        const double mu_x = r[0][x], mu_y = r[1][x];
        const double sxx = double(r[2][x]) - mu_x * mu_x, syy = double(r[3][x]) - mu_y * mu_y, sxy = double(r[4][x]) - mu_x * mu_y;
        A1 = 2 * mu_x * mu_y + kC1, A2 = 2 * sxy + kC2;
        B1 = mu_x * mu_x + mu_y * mu_y + kC1, B2 = sxx + syy + kC2;
      };
      if (grad) {
        for (int x = 0; x < W; ++x) {
          double A1, A2, B1, B2;
          terms(x, A1, A2, B1, B2);
          const double S = (A1 * A2) / (B1 * B2);
          rowS[x] = S;
          // sxx and sxy expanded; times d(mean)/dS.
          const double mu_x = r[0][x], mu_y = r[1][x];
          const double dExx = -S / B2;
          const double dExy = 2 * A1 / (B1 * B2);
          const double dmu = 2 * mu_y * A2 / (B1 * B2) - 2 * mu_x * S / B1 + 2 * mu_x * S / B2 - mu_y * dExy;
          gm[x] = float(dmu * invN);
          gexx[x] = float(dExx * invN);
          gexy[x] = float(dExy * invN);
        }
      } else {
        for (int x = 0; x < W; ++x) {
          double A1, A2, B1, B2;
          terms(x, A1, A2, B1, B2);
          rowS[x] = (A1 * A2) / (B1 * B2);
        }
      }
      double total = 0;
      for (int x = 0; x < W; ++x) total += rowS[x];
      s.rowSums[it] = total;
    }
    if (!grad) return;
    sync.arrive_and_wait();
    // 3: the adjoint blur of the three derivative maps, horizontally (into the first three planes).
    for (int it = b; it < e; ++it) {
      const int c = it / H, y = it % H;
      for (int k = 0; k < 3; ++k) blurRow(plane(c, 5 + k) + size_t(y) * W, plane(c, k) + size_t(y) * W, W);
    }
    sync.arrive_and_wait();
    // 4: vertically, and the chain rule through x^2 and xy.
    for (int it = b; it < e; ++it) {
      const int c = it / H, y = it % H;
      for (int k = 0; k < 3; ++k) blurColumn(plane(c, k), r[k], y, W, H);
      for (int x = 0; x < W; ++x) {
        const size_t p = size_t(y) * W + x;
        (*grad)[p * 3 + c] = r[0][x] + 2.0f * render[p * 3 + c] * r[1][x] + target[p * 3 + c] * r[2][x];
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& t : pool) t.join();
  // Rows in order: the same total for any number of threads.
  double total = 0;
  for (double v : s.rowSums) total += v;
  return total * invN;
}

LossValue photometricLoss(const std::vector<float>& render, const std::vector<float>& target, int W, int H, double lambda,
                          std::vector<float>* grad, SsimScratch* scratch) {
  const size_t n = size_t(W) * H * 3;
  if (render.size() != n || target.size() != n) throw std::runtime_error("loss: image sizes differ");
  LossValue v;
  v.ssim = ssim(render, target, W, H, grad, scratch);  // grad: d(SSIM)/d(render) for now
  double l1 = 0, se = 0;
  for (size_t i = 0; i < n; ++i) {
    const double d = double(render[i]) - double(target[i]);
    l1 += std::abs(d);
    se += d * d;
  }
  v.l1 = l1 / double(n);
  v.mse = se / double(n);
  v.loss = (1 - lambda) * v.l1 + lambda * (1 - v.ssim);
  if (grad) {
    const double l1Grad = (1 - lambda) / double(n);  // of |d|, times the sign of d
    for (size_t i = 0; i < n; ++i) {
      const float a = render[i], b = target[i];
      const double s = a > b ? l1Grad : (a < b ? -l1Grad : 0.0);
      (*grad)[i] = float(s - lambda * (*grad)[i]);
    }
  }
  return v;
}

double psnr(const std::vector<float>& a, const std::vector<float>& b) {
  double se = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    double d = std::clamp(double(a[i]), 0.0, 1.0) - double(b[i]);
    se += d * d;
  }
  double mse = se / double(std::max<size_t>(1, a.size()));
  return mse > 0 ? -10.0 * std::log10(mse) : 99.0;
}

}  // namespace splatrel
