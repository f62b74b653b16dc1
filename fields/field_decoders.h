#pragma once
// The decoders of a fitted relationship field (RUN/fields.bin): the relation, instance and semantic heads and the
// text-space bases their outputs live in.
#include <Eigen/Core>
#include <glm/glm.hpp>

#include <string>
#include <vector>

#include "fields/heads/mlp.h"

namespace splatrel {

// The decoders of a fitted field and what a query needs with them: RUN/fields.bin (docs/formats.md).
struct FieldDecoders {
  std::string encoderId;  // the text encoder of the store: queries must embed with the same one
  int textDim = 0;
  uint32_t channels = 0;   // C: latent channels per Gaussian
  glm::vec3 center{0.0f};  // positions enter the decoder as (x - center) / extent
  float extent = 1.0f;
  Eigen::MatrixXf relationBasis;  // K x textDim, orthonormal rows: the relation feature is basis^T y
  Mlp relation;                   // [F_ray, F_query, x_ray, x_query] (2C + 6) -> hidden -> hidden -> K
  Mlp instance;                   // F (C) -> instanceDim, L2-normalized after
  Eigen::MatrixXf semanticBasis;  // Ks x textDim, orthonormal rows spanning the class-name embeddings (0 rows: no head)
  Mlp semantic;                   // F (C) -> hidden -> Ks: the semantic feature is semanticBasis^T y
  // Design "conditioned": `relation` is the head [F_gaussian, F_query, x_gaussian, x_query] -> renderDims, rendered
  // per query, and the relation feature of a pixel is basis^T (projection . rendered); empty projection: factorized.
  Eigen::MatrixXf projection;  // K x renderDims
  bool conditioned() const { return projection.size() > 0; }

  // The relations the field was trained on: the store's predicate sets ("none" first) and each one's unit
  // direction in basis coordinates (columns). Empty in fields.bin files from before it was recorded.
  std::vector<std::string> vocabulary;
  Eigen::MatrixXf vocabularyCoords;  // K x vocabulary.size()

  bool hasSemantic() const { return semanticBasis.rows() > 0; }

  int relationInputs() const { return 2 * int(channels) + 6; }
  // Fills column `col` of X (relationInputs() rows) for a (ray, query) pair.
  void relationInput(const float* fRay, const float* fQuery, const glm::vec3& xRay, const glm::vec3& xQuery, Eigen::MatrixXf& X,
                     Eigen::Index col) const;
  // A text embedding (textDim) in basis coordinates (K): r . e = y . project(e) for r = basis^T y.
  Eigen::VectorXf project(const std::vector<float>& embedding) const;
  // The same in the semantic basis.
  Eigen::VectorXf projectSemantic(const std::vector<float>& embedding) const;

  void save(const std::string& path) const;  // atomic
  static FieldDecoders load(const std::string& path);
};

}  // namespace splatrel
