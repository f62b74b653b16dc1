#pragma once
// The cosine loss the field's heads share (relation, conditioned relation, semantic): 1 - cos(y, t) of a prediction
// y against a unit target t, and its gradient with respect to y.
#include <Eigen/Dense>

#include <algorithm>

namespace splatrel {

// Returns cos(y, t) (t of unit length) and writes grad = scale (t / |y| - cos y / |y|^2), i.e. scale x dcos/dy:
// scale = -w gives the gradient of w (1 - cos), the term the objective adds. A y shorter than kMinNorm has no
// direction to learn: cos 0 and a zero gradient (a 1 / |y| gradient there was the conditioned design's overflow).
constexpr float kCosineMinNorm = 1e-6f;
template <class Y, class T, class G>
float cosineLossGradient(const Y& y, const T& t, float scale, G&& grad) {
  const float yn = y.norm();
  if (!(yn >= kCosineMinNorm)) {
    grad.setZero();
    return 0.0f;
  }
  const float cosv = y.dot(t) / yn;
  grad = scale * (t / yn - cosv * y / (yn * yn));
  return cosv;
}

}  // namespace splatrel
