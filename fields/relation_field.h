#pragma once
// The relationship field on Gaussian splats, factorized design: every Gaussian carries a latent of C channels,
// rendered once per view through the rasterizer's feature channels; decoders on the host turn rendered latents
// into an instance embedding (one pixel) and a relationship feature (a pair of pixels: the rendered "ray" pixel
// and the query pixel, with their 3D points). docs/fields.md has the design and its measurements.
#include <Eigen/Dense>
#include <glm/glm.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/optim/vector_adam.h"
#include "engine/train/feature_objective.h"
#include "fields/field_decoders.h"
#include "fields/field_options.h"
#include "fields/supervision/pair_sampler.h"
#include "fields/supervision/relationship_store.h"

namespace splatrel {

// Rows: an orthonormal basis of the span of `vectors` (the leading singular directions, at most maxRank; those
// below 1e-4 of the largest singular value are dropped).
Eigen::MatrixXf spanBasis(const std::vector<std::vector<float>>& vectors, int maxRank);

// The field losses of `fit --fields` (a FeatureObjective of the engine's trainer): per step, pixel pairs of the
// training view from the store; the relation decoder's cosine loss against the store's target
// dict[(seg[query], seg[ray])] ("none" down-weighted), and an instance contrastive loss over the same pixels
// (same mask: pulled together; different masks: pushed past the margin).
class RelationFieldObjective : public FeatureObjective {
 public:
  // `dataDir`: where the dataset's supervision lives (frames are matched to training views by image file stem).
  RelationFieldObjective(const Dataset& data, const std::string& dataDir, const FieldOptions& options, uint32_t seed);
  bool active(int step) const override { return step >= opt_.start && (step - opt_.start) % opt_.every == 0; }
  std::vector<uint8_t> featureRegions(const View& view, size_t trainIndex, int step) const override;
  double step(const FeatureFrame& frame, std::vector<float>& gradFeatures) override { return evaluate(frame, gradFeatures, true); }
  // The loss of a frame and its gradient with respect to the rendered features (added into gradFeatures); with
  // `update` the decoders take their Adam step too. The pairs depend only on (seed, frame.step).
  double evaluate(const FeatureFrame& frame, std::vector<float>& gradFeatures, bool update);
  std::string saveState() const override;
  void loadState(const std::string& bytes, const std::string& where) override;
  void writeOutputs(const std::string& runDir) const override;
  std::string progress() const override;

  const FieldDecoders& decoders() const { return dec_; }
  const RelationshipStore& store() const { return store_; }
  // Training views with supervision (masks in the store).
  size_t supervisedViews() const;

 private:
  struct PairSample {  // a sampled (ray, query) pair at the frame's pixels
    size_t ray, query;
    uint32_t target;
    bool sameMask;
    int queryMark;
  };
  using PointOf = std::function<glm::vec3(size_t pixel)>;  // a pixel's rendered 3D point
  float pairWeight(const PairSample& s) const;
  // The conditioned design's relation loss of a batch (adds the pixel gradients into grad, the Gaussians' into
  // frame.gradGaussianFeatures): the head on the Gaussians each ray pixel blends, one query per pair (the paper's
  // sampler), or on every Gaussian for a few query masks rendered as channels.
  double conditionedLossOnRays(const FeatureFrame& f, const std::vector<PairSample>& batch, const PointOf& pointOf,
                               std::vector<float>& grad, bool update);
  double conditionedLossOnMasks(const FeatureFrame& f, const std::vector<PairSample>& batch, const PointOf& pointOf,
                                std::vector<float>& grad, bool update);
  void stepHeadAndProjection(const Eigen::MatrixXf& dProj);
  // The other terms of evaluate(), each returning its loss: the factorized relation head (pixel gradients into
  // grad), the instance contrastive loss over the same pairs and the semantic cosine loss at the pairs' pixels
  // (their pixel gradients returned in dX, added by the caller in a fixed order: same bits).
  double factorizedRelationLoss(const FeatureFrame& f, const std::vector<PairSample>& batch, const PointOf& pointOf,
                                std::vector<float>& grad, bool update);
  double instanceLoss(const FeatureFrame& f, const std::vector<PairSample>& batch, bool update, Eigen::MatrixXf& dX);
  double semanticLoss(const FeatureFrame& f, const std::vector<std::pair<size_t, uint32_t>>& pixelClass, bool update, Eigen::MatrixXf& dX);

  FieldOptions opt_;
  uint32_t seed_;
  RelationshipStore store_;
  std::unique_ptr<PairSampler> sampler_;
  std::vector<int> storeImage_;  // per training view: its store image, -1 without masks
  FieldDecoders dec_;
  VectorAdam adamRelation_, adamInstance_, adamSemantic_, adamProjection_;
  std::vector<Eigen::VectorXf> targetCoords_;  // per store embedding id: its unit direction in basis coordinates
  std::vector<Eigen::VectorXf> classCoords_;   // per store class id: its unit direction in the semantic basis
  double lastRelation_ = 0, lastInstance_ = 0, lastSemantic_ = 0;
  size_t lastPairs_ = 0, lastColumns_ = 0;  // pairs, and head columns of the conditioned design
};

}  // namespace splatrel
