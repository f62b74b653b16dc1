// The field's loss terms on their own (fields/losses/): each gradient against central finite differences.
#include <catch2/catch.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "fields/losses/contrastive_loss.h"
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

TEST_CASE("contrastive loss: the instance term and its gradient match finite differences", "[gradients][fields]") {
  // Three pairs: one mask (pulled together), two masks under the margin (pushed apart), two masks past it (nothing).
  Eigen::MatrixXd U(4, 6);
  U << 0.9, 0.2, 1.0, 0.8, -0.3, -1.0,  //
      0.1, 0.7, -0.2, 0.3, 0.9, 0.1,    //
      -0.4, 0.1, 0.3, -0.5, 0.2, 0.2,   //
      0.2, -0.6, 0.1, 0.4, 0.5, 0.0;
  const std::vector<uint8_t> same = {1, 0, 0};
  const float margin = 1.2f, weight = 0.4f;
  auto loss = [&](const Eigen::MatrixXd& X) {
    double sum = 0;
    for (int b = 0; b < 3; ++b) {
      const double dist = (X.col(b).normalized() - X.col(3 + b).normalized()).norm();
      sum += same[size_t(b)] ? dist * dist : std::pow(std::max(0.0, double(margin) - dist), 2.0);
    }
    return weight * sum;
  };
  // The pairs are where the case says: the third past the margin, the second under it.
  CHECK((U.col(1).normalized() - U.col(4).normalized()).norm() < margin);
  CHECK((U.col(2).normalized() - U.col(5).normalized()).norm() > margin);
  Eigen::MatrixXf dU;
  const double value = contrastiveLossGradient(U.cast<float>(), same, margin, weight, dU);
  CHECK(weight * value == Approx(loss(U)).epsilon(1e-5));
  REQUIRE(dU.rows() == 4);
  REQUIRE(dU.cols() == 6);
  for (int c = 0; c < 6; ++c)
    for (int r = 0; r < 4; ++r) {
      Eigen::MatrixXd a = U, b = U;
      a(r, c) += 1e-6, b(r, c) -= 1e-6;
      CHECK(dU(r, c) == Approx((loss(a) - loss(b)) / 2e-6).margin(1e-5));
    }
  CHECK(dU.col(2).norm() == 0.0f);  // past the margin: no gradient
  CHECK(dU.col(5).norm() == 0.0f);
  CHECK_THROWS_AS(contrastiveLossGradient(U.cast<float>(), {1, 0}, margin, weight, dU), std::invalid_argument);
}
