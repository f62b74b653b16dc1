#include "engine/optim/image_loss.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace splatrel {

namespace {
constexpr int kWin = 11, kHalf = 5;
constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;

const std::vector<double>& window() {
  static std::vector<double> w = [] {
    std::vector<double> g(kWin);
    double s = 0;
    for (int i = 0; i < kWin; ++i) s += g[i] = std::exp(-double((i - kHalf) * (i - kHalf)) / (2 * 1.5 * 1.5));
    for (double& v : g) v /= s;
    return g;
  }();
  return w;
}

// Separable Gaussian blur with zero padding of a single-channel plane. The kernel is symmetric, so this is
// also its own adjoint. Interior pixels take all 11 taps without bounds checks and rows are blurred whole, so the
// compiler vectorizes both passes (the loss runs on the host every step). Float planes: twice the SIMD width of
// double; the per-pixel SSIM terms and the sums are formed in double (ssimChannel).
void blur(const std::vector<float>& in, std::vector<float>& out, int W, int H) {
  const auto& gv = window();
  float g[kWin];
  for (int k = 0; k < kWin; ++k) g[k] = float(gv[k]);
  std::vector<float> tmp(in.size());
  out.assign(in.size(), 0.0f);
  auto edge = [&](const float* r, int x) {
    float s = 0;
    for (int k = -kHalf; k <= kHalf; ++k) {
      int xx = x + k;
      if (xx >= 0 && xx < W) s += g[k + kHalf] * r[xx];
    }
    return s;
  };
  const int x0 = std::min(kHalf, W), x1 = std::max(x0, W - kHalf);
  for (int y = 0; y < H; ++y) {
    const float* r = &in[size_t(y) * W];
    float* t = &tmp[size_t(y) * W];
    for (int x = 0; x < x0; ++x) t[x] = edge(r, x);
    for (int x = x0; x < x1; ++x) {
      float s = 0;
      for (int k = 0; k < kWin; ++k) s += g[k] * r[x - kHalf + k];
      t[x] = s;
    }
    for (int x = x1; x < W; ++x) t[x] = edge(r, x);
  }
  for (int y = 0; y < H; ++y) {
    float* o = &out[size_t(y) * W];
    for (int k = -kHalf; k <= kHalf; ++k) {
      const int yy = y + k;
      if (yy < 0 || yy >= H) continue;
      const float gk = g[k + kHalf];
      const float* t = &tmp[size_t(yy) * W];
      for (int x = 0; x < W; ++x) o[x] += gk * t[x];
    }
  }
}
}  // namespace

double LossValue::psnr() const { return mse > 0 ? -10.0 * std::log10(mse) : 99.0; }

namespace {
// SSIM of one channel; adds d(mean SSIM)/d(render) into grad (interleaved RGB) when it is non-null.
double ssimChannel(const std::vector<float>& render, const std::vector<float>& target, int W, int H, int c, double invN,
                   std::vector<float>* grad) {
  const size_t P = size_t(W) * H;
  std::vector<float> x(P), y(P), xx(P), yy(P), xy(P), mx, my, exx, eyy, exy;
  for (size_t p = 0; p < P; ++p) {
    x[p] = render[p * 3 + c];
    y[p] = target[p * 3 + c];
    xx[p] = x[p] * x[p];
    yy[p] = y[p] * y[p];
    xy[p] = x[p] * y[p];
  }
  blur(x, mx, W, H);
  blur(y, my, W, H);
  blur(xx, exx, W, H);
  blur(yy, eyy, W, H);
  blur(xy, exy, W, H);
  std::vector<float> gm(grad ? P : 0), gexx(grad ? P : 0), gexy(grad ? P : 0);
  double total = 0;
  for (size_t p = 0; p < P; ++p) {
    const double mu_x = mx[p], mu_y = my[p];
    const double sxx = double(exx[p]) - mu_x * mu_x, syy = double(eyy[p]) - mu_y * mu_y, sxy = double(exy[p]) - mu_x * mu_y;
    double A1 = 2 * mu_x * mu_y + kC1, A2 = 2 * sxy + kC2;
    double B1 = mu_x * mu_x + mu_y * mu_y + kC1, B2 = sxx + syy + kC2;
    double S = (A1 * A2) / (B1 * B2);
    total += S;
    if (grad) {
      // dS with respect to the blurred maps mu_x, E[x^2], E[xy] (sxx and sxy expanded), times d(mean)/dS.
      double dExx = -S / B2;
      double dExy = 2 * A1 / (B1 * B2);
      double dmu = 2 * mu_y * A2 / (B1 * B2) - 2 * mu_x * S / B1 + 2 * mu_x * S / B2 - mu_y * dExy;
      gm[p] = float(dmu * invN);
      gexx[p] = float(dExx * invN);
      gexy[p] = float(dExy * invN);
    }
  }
  if (grad) {
    std::vector<float> b1, b2, b3;
    blur(gm, b1, W, H);
    blur(gexx, b2, W, H);
    blur(gexy, b3, W, H);
    for (size_t p = 0; p < P; ++p) (*grad)[p * 3 + c] = b1[p] + 2.0f * x[p] * b2[p] + y[p] * b3[p];
  }
  return total;
}
}  // namespace

double ssim(const std::vector<float>& render, const std::vector<float>& target, int W, int H, std::vector<float>* grad) {
  const size_t P = size_t(W) * H;
  if (render.size() != P * 3 || target.size() != P * 3) throw std::runtime_error("ssim: image sizes differ");
  if (grad) grad->assign(P * 3, 0.0f);
  const double invN = 1.0 / double(P * 3);
  // One thread per channel: each writes its own channel of grad; the totals are added in channel order.
  double totals[3] = {0, 0, 0};
  std::thread t1([&] { totals[1] = ssimChannel(render, target, W, H, 1, invN, grad); });
  std::thread t2([&] { totals[2] = ssimChannel(render, target, W, H, 2, invN, grad); });
  totals[0] = ssimChannel(render, target, W, H, 0, invN, grad);
  t1.join();
  t2.join();
  return (totals[0] + totals[1] + totals[2]) * invN;
}

LossValue photometricLoss(const std::vector<float>& render, const std::vector<float>& target, int W, int H, double lambda,
                          std::vector<float>* grad) {
  const size_t n = size_t(W) * H * 3;
  if (render.size() != n || target.size() != n) throw std::runtime_error("loss: image sizes differ");
  LossValue v;
  std::vector<float> gs;
  v.ssim = ssim(render, target, W, H, grad ? &gs : nullptr);
  double l1 = 0, se = 0;
  for (size_t i = 0; i < n; ++i) {
    double d = double(render[i]) - double(target[i]);
    l1 += std::abs(d);
    se += d * d;
  }
  v.l1 = l1 / double(n);
  v.mse = se / double(n);
  v.loss = (1 - lambda) * v.l1 + lambda * (1 - v.ssim);
  if (grad) {
    grad->resize(n);
    for (size_t i = 0; i < n; ++i) {
      double d = double(render[i]) - double(target[i]);
      double s = d > 0 ? 1.0 : (d < 0 ? -1.0 : 0.0);
      (*grad)[i] = float((1 - lambda) * s / double(n) - lambda * gs[i]);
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
