// The field's loss terms on their own (fields/losses/): each gradient against central finite differences.
#include <catch2/catch.hpp>

#include <Eigen/Dense>

#include <cmath>

#include "fields/losses/cosine_loss.h"

using namespace splatrel;

TEST_CASE("cosine loss: w (1 - cos) and its gradient match finite differences", "[gradients][fields]") {
  Eigen::VectorXd y(5), t(5);
  y << 0.3, -1.2, 0.7, 2.0, -0.4;
  t << 0.5, 0.1, -0.3, 0.8, 0.2;
  t.normalize();
  const float w = 0.7f;
  const Eigen::VectorXf yf = y.cast<float>(), tf = t.cast<float>();
  Eigen::VectorXf grad(5);
  const float c = cosineLossGradient(yf, tf, -w, grad);
  CHECK(c == Approx(y.dot(t) / y.norm()).epsilon(1e-5));
  auto loss = [&](const Eigen::VectorXd& v) { return w * (1.0 - v.dot(t) / v.norm()); };
  for (int k = 0; k < 5; ++k) {
    Eigen::VectorXd a = y, b = y;
    a[k] += 1e-6, b[k] -= 1e-6;
    CHECK(grad[k] == Approx((loss(a) - loss(b)) / 2e-6).margin(1e-5));
  }
  // Into a column of a matrix, as the objective writes it.
  Eigen::MatrixXf Y = Eigen::MatrixXf::Zero(5, 2), dY = Eigen::MatrixXf::Zero(5, 2);
  Y.col(1) = yf;
  cosineLossGradient(Y.col(1), tf, -w, dY.col(1));
  CHECK((dY.col(1) - grad).norm() == 0.0f);
  CHECK(dY.col(0).norm() == 0.0f);
}

TEST_CASE("cosine loss: a prediction of (near) zero length gives cos 0 and a zero gradient, not an overflow", "[fields]") {
  Eigen::VectorXf t = Eigen::VectorXf::Ones(4).normalized(), grad(4);
  for (float scale : {0.0f, 1e-9f, 1e-7f}) {
    const Eigen::VectorXf y = Eigen::VectorXf::Constant(4, scale);
    grad.setConstant(7.0f);
    CHECK(cosineLossGradient(y, t, -1.0f, grad) == 0.0f);
    CHECK(grad.norm() == 0.0f);
  }
  const Eigen::VectorXf y = Eigen::VectorXf::Constant(4, 1e-5f);  // short but with a direction: the usual gradient, finite
  CHECK(cosineLossGradient(y, t, -1.0f, grad) == Approx(1.0f));
  CHECK(std::isfinite(grad.norm()));
  const Eigen::VectorXf bad = Eigen::VectorXf::Constant(4, std::nanf(""));
  CHECK(cosineLossGradient(bad, t, -1.0f, grad) == 0.0f);
  CHECK(grad.norm() == 0.0f);
}
