#pragma once
// The photometric loss (L1 + D-SSIM) with its gradient on the host, and PSNR.
#include <vector>

namespace splatrel {

// Value of the photometric loss (1 - lambda) L1 + lambda (1 - SSIM) and its parts.
struct LossValue {
  double loss = 0, l1 = 0, ssim = 0, mse = 0;
  double psnr() const;
};

// The planes SSIM works in, kept from call to call (a fit computes it every step at one size: no allocation and
// no page faults per step). Without one, a call allocates its own.
struct SsimScratch {
  std::vector<float> planes;
  std::vector<double> rowSums;
};

// SSIM with the standard 11x11 Gaussian window (sigma 1.5), zero padding, C1 = 0.01^2, C2 = 0.03^2, mean over
// pixels and channels. Images are interleaved RGB, width x height. When grad is non-null it receives d(value)/d(render).
double ssim(const std::vector<float>& render, const std::vector<float>& target, int width, int height, std::vector<float>* grad = nullptr,
            SsimScratch* scratch = nullptr);

// The training loss of 3DGS with lambda = 0.2; grad (3 per pixel) receives dL/d(render).
LossValue photometricLoss(const std::vector<float>& render, const std::vector<float>& target, int width, int height, double lambda,
                          std::vector<float>* grad, SsimScratch* scratch = nullptr);

// Mean squared error and PSNR (dB) of two RGB images.
double psnr(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace splatrel
