#pragma once
// A small fully connected network on the host (Eigen): ReLU hidden layers, a linear output layer. Columns of a
// batch matrix are samples. Single-threaded Eigen products: the same inputs give the same bits.
#include <Eigen/Dense>

#include <cstdint>
#include <string>
#include <vector>

namespace splatrel {

class Mlp {
 public:
  Mlp() = default;
  // sizes: inputs, hidden widths..., outputs. Weights He-uniform from `seed`, biases zero.
  Mlp(std::vector<int> sizes, uint32_t seed);
  int inputs() const { return sizes_.front(); }
  int outputs() const { return sizes_.back(); }
  const std::vector<int>& sizes() const { return sizes_; }

  // Forward of a batch X (inputs x B), keeping the activations for backward().
  const Eigen::MatrixXf& forward(const Eigen::MatrixXf& X);
  // Back-propagates dL/dY (outputs x B) of the last forward: adds dL/dparameters into grads(), returns dL/dX.
  Eigen::MatrixXf backward(const Eigen::MatrixXf& dY);
  // Forward without keeping anything (queries).
  Eigen::MatrixXf apply(const Eigen::MatrixXf& X) const;
  // The last hidden layer's activations (hidden x B) and the output layer, for queries that need only dot
  // products of the output with a few fixed vectors: y . v = h . (W^T v) + b . v.
  Eigen::MatrixXf applyHidden(const Eigen::MatrixXf& X) const;
  // The same network with the inputs `rows` held at `values`: their first-layer terms fold into its bias, and the
  // returned network takes the remaining inputs in their order. For queries whose one side is fixed.
  Mlp withFixedInputs(const std::vector<int>& rows, const Eigen::VectorXf& values) const;
  // Forward into caller-owned buffers (hidden and output, resized as needed): no allocation in a loop of chunks.
  void applyInto(const Eigen::Ref<const Eigen::MatrixXf>& X, Eigen::MatrixXf& h0, Eigen::MatrixXf& h1, Eigen::MatrixXf& Y) const;
  Eigen::Map<const Eigen::MatrixXf> outputWeights() const;
  Eigen::Map<const Eigen::VectorXf> outputBias() const;

  // All weights and biases, layer by layer (W column-major outputs x inputs, then b); gradients alike.
  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }
  std::vector<float>& grads() { return grads_; }
  void zeroGrads() { std::fill(grads_.begin(), grads_.end(), 0.0f); }

 private:
  size_t offsetW(size_t layer) const { return offsets_[layer]; }
  size_t offsetB(size_t layer) const { return offsets_[layer] + size_t(sizes_[layer + 1]) * size_t(sizes_[layer]); }
  std::vector<int> sizes_;
  std::vector<size_t> offsets_;
  std::vector<float> params_, grads_;
  std::vector<Eigen::MatrixXf> acts_;  // acts_[l]: input of layer l (post-ReLU for l > 0); acts_.back(): output
};

}  // namespace splatrel
