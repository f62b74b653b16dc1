#pragma once
// The cosine loss the field's heads share (relation, conditioned relation, semantic): 1 - cos(y, t) of a prediction
// y against a unit target t, and its gradient with respect to y.
#include <Eigen/Dense>

#include <algorithm>

namespace splatrel {

// Returns cos(y, t) (t of unit length, |y| floored at 1e-8) and writes grad = scale (t / |y| - cos y / |y|^2), i.e.
// scale x dcos/dy: scale = -w gives the gradient of w (1 - cos), the term the objective adds.
template <class Y, class T, class G>
float cosineLossGradient(const Y& y, const T& t, float scale, G&& grad) {
  const float yn = std::max(y.norm(), 1e-8f);
  const float cosv = y.dot(t) / yn;
  grad = scale * (t / yn - cosv * y / (yn * yn));
  return cosv;
}

}  // namespace splatrel
