#pragma once
// The relationship field on Gaussian splats, factorized design: every Gaussian carries a latent of C channels,
// rendered once per view through the rasterizer's feature channels; decoders on the host turn rendered latents
// into an instance embedding (one pixel) and a relationship feature (a pair of pixels: the rendered "ray" pixel
// and the query pixel, with their 3D points). docs/fields.md has the design and its measurements.
#include <Eigen/Dense>
#include <glm/glm.hpp>

#include <memory>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/io/option_table.h"
#include "engine/optim/vector_adam.h"
#include "engine/train/feature_objective.h"
#include "fields/heads/mlp.h"
#include "fields/supervision/pair_sampler.h"
#include "fields/supervision/relationship_store.h"

namespace splatrel {

// How `fit --fields` trains the fields (saved to RUN/config.json with the fit's options).
struct FieldOptions {
  bool enabled = false;           // train the fields (needs DATA/relations/store.bin, from `splatrel supervise`)
  // factorized: latents rendered once, the pair decoder on rendered pixels; conditioned (the paper's): a head gives
  // every Gaussian a feature per sampled query, rendered per query (docs/fields.md compares them).
  std::string design = "factorized";
  int queries = 4;                // conditioned: query masks per step (their pairs are kept, the others dropped)
  int renderDims = 16;            // conditioned: channels the head renders per query (a linear map takes them to the basis)
  std::string store;              // the relationship store; empty: DATA/relations/store.bin
  int channels = 16;              // latent channels per Gaussian (the fit's --features)
  int start = 500;                // field losses from this step on (the geometry settles first)
  int every = 1;                  // then on every this many steps (the others render color only)
  int pairs = 4096;               // (ray, query) pixel pairs per step
  // share of the view's 16x16 regions (of those with masks) a step draws its pairs from and renders the latents
  // in, drawn anew each step (1: the whole view); the conditioned design renders whole views
  double area = 0.5;
  int hidden = 64;                // width of the relation decoder's two hidden layers
  int basis = 64;                 // the relation decoder predicts in at most this many directions of the text space
  int instanceDim = 16;           // instance embedding size
  double lr = 1e-3;               // decoders' learning rate
  double noneWeight = 0.5;        // weight of pairs whose target is "none" (lower: the teacher may have missed a relation)
  double selfWeight = 1.0;        // weight of pairs inside one mask (certainly "none": nothing relates to itself)
  double relatedFraction = 0.5;   // share of sampled pairs with a related target (< 0: as the masks fall)
  double instanceWeight = 0.1;    // weight of the instance contrastive loss
  double instanceMargin = 1.0;    // different masks are pushed this far apart
  double semanticWeight = 0.5;    // weight of the semantic cosine loss (class names of the teacher's `objects`)
};
const options::Table<FieldOptions>& fieldOptionTable();

// Rows: an orthonormal basis of the span of `vectors` (the leading singular directions, at most maxRank; those
// below 1e-4 of the largest singular value are dropped).
Eigen::MatrixXf spanBasis(const std::vector<std::vector<float>>& vectors, int maxRank);

// The decoders of a fitted field and what a query needs with them: RUN/fields.bin (docs/formats.md).
struct FieldDecoders {
  std::string encoderId;           // the text encoder of the store: queries must embed with the same one
  int textDim = 0;
  uint32_t channels = 0;           // C: latent channels per Gaussian
  glm::vec3 center{0.0f};          // positions enter the decoder as (x - center) / extent
  float extent = 1.0f;
  Eigen::MatrixXf relationBasis;   // K x textDim, orthonormal rows: the relation feature is basis^T y
  Mlp relation;                    // [F_ray, F_query, x_ray, x_query] (2C + 6) -> hidden -> hidden -> K
  Mlp instance;                    // F (C) -> instanceDim, L2-normalized after
  Eigen::MatrixXf semanticBasis;   // Ks x textDim, orthonormal rows spanning the class-name embeddings (0 rows: no head)
  Mlp semantic;                    // F (C) -> hidden -> Ks: the semantic feature is semanticBasis^T y
  // Design "conditioned": `relation` is the head [F_gaussian, F_query, x_gaussian, x_query] -> renderDims, rendered
  // per query, and the relation feature of a pixel is basis^T (projection . rendered); empty projection: factorized.
  Eigen::MatrixXf projection;      // K x renderDims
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
  size_t lastPairs_ = 0;
};

}  // namespace splatrel
