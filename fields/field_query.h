#pragma once
// Queries of a fitted relationship field: render a view with its latents, pick a query point, score every pixel
// for a relation phrase against canonical negatives (RelationField's relevancy, after LERF).
#include <glm/glm.hpp>

#include <string>
#include <vector>

#include "engine/raster/camera.h"
#include "engine/raster/gaussian_model.h"
#include "engine/raster/splat_rasterizer.h"
#include "fields/field_decoders.h"
#include "fields/supervision/relationship_store.h"
#include "fields/supervision/text_encoder.h"

namespace splatrel {

// Canonical: the paper's relevancy, the phrase against the canonical negatives. Vocabulary: where the phrase is one
// of the predicates the field was trained on, every trained predicate set that holds it against every set that does
// not (and the canonical negatives); other phrases fall back to canonical. docs/fields.md says why.
enum class RelevancyMode { Vocabulary, Canonical };

// How relevancy is computed and shown (docs/fields.md).
struct RelevancyOptions {
  RelevancyMode mode = RelevancyMode::Vocabulary;
  float temperature = 10.0f;  // softmax temperature on cosine similarities
  float threshold = 0.5f;     // maps are shown, and instances count as answers, above this
  std::vector<std::string> relationNegatives{"none", "next to", "and"};
  std::vector<std::string> objectNegatives{"object", "things", "stuff", "texture"};
};

// One view rendered with a field model, pixel-major.
struct FieldView {
  Camera camera;
  std::vector<float> rgb;         // 3 per pixel, background included
  std::vector<float> alpha;       // 1 - transmittance
  std::vector<float> depth;       // expected camera depth (sum w z / alpha), 0 on background
  std::vector<float> features;    // C per pixel
  std::vector<glm::vec3> points;  // world point of each pixel at its depth
};

// Renders `cam` with the model's C channels (C = the model's feature channels).
FieldView renderFieldView(SplatRasterizer& raster, GaussianDeviceArrays& dev, const GaussianModel& model, const Camera& cam, int shDegree,
                          const glm::vec3& background);

// The query: a 3D point and the latent there.
struct QueryPoint {
  glm::vec3 position{0.0f};
  std::vector<float> feature;  // C
};
// The query at pixel (x, y) of a view: its rendered latent and the point at its depth. Throws when the pixel is
// outside the image or on background (alpha < 0.5).
QueryPoint queryAtPixel(const FieldView& view, int x, int y);

// The query at a world point: the latents of the Gaussians around it, each weighted by its opacity times its
// density there (exp(-d^T Sigma^-1 d / 2), within 3 sigma). Throws where no Gaussian covers the point, naming the
// distance to the nearest center.
QueryPoint queryAtPoint(const GaussianModel& model, const glm::vec3& point);

// The text encoder a field's queries must use: `spec` (hash | table:FILE | http:URL) or, when empty, the one named
// by the field when it can be rebuilt offline (the hash encoder). Refuses an encoder whose id differs from the
// field's, naming both.
// `apiKey`: for an http encoder only.
std::unique_ptr<TextEncoder> queryTextEncoder(const FieldDecoders& dec, const std::string& spec, const std::string& apiKey = {});

// The directions a relation phrase is scored with, in the decoder's basis coordinates (columns): rho =
// sigmoid(T (max_i cos(r, positive_i) - max_j cos(r, negative_j))), which is the paper's min over negatives of the
// pairwise softmax when there is one positive. Canonical: the phrase itself against `negatives`. Vocabulary (where
// `text`, normalized, is a predicate of a trained set): the sets holding it against the other sets and `negatives`.
struct RelationTerms {
  Eigen::MatrixXf positives, negatives;
  bool vocabulary = false;           // the vocabulary rule applied (false: canonical)
  std::vector<std::string> matched;  // the trained sets holding the phrase
};
RelationTerms relationTerms(const FieldDecoders& dec, const std::string& text, const std::vector<float>& phrase,
                            const std::vector<std::vector<float>>& negatives, RelevancyMode mode);

// Relevancy of every pixel of `view` for relation `phrase` with the query point: role Subject scores "the query
// <phrase> the pixel" ("what is <click> standing on?"), role Object "the pixel <phrase> the query" ("what is
// standing on <click>?"). rho = min_i sigmoid(T (cos(r, phrase) - cos(r, negative_i))); 0 on background.
std::vector<float> relationRelevancy(const FieldDecoders& dec, const FieldView& view, const QueryPoint& query, QueryRole role,
                                     const RelationTerms& terms, float temperature);

// Open-vocabulary object relevancy of every pixel: the semantic feature against `phrase` and the object negatives
// ("object", "things", "stuff", "texture"), the same pairwise softmax; 0 on background. Needs the semantic head.
std::vector<float> objectRelevancy(const FieldDecoders& dec, const FieldView& view, const std::vector<float>& phrase,
                                   const std::vector<std::vector<float>>& negatives, float temperature);

// Per-Gaussian relevancy: each Gaussian's own latent and center stand for the rendered pixel (a 3D query of the
// field, for viewers and exports). Same rule and roles as relationRelevancy.
std::vector<float> gaussianRelationRelevancy(const FieldDecoders& dec, const GaussianModel& model, const QueryPoint& query, QueryRole role,
                                             const RelationTerms& terms, float temperature);

// Relevancy of many points against one query, relation phrase and role: the relation decoder with the query's side
// folded into its first layer (Mlp::withFixedInputs), applied in chunks of 1024 points on up to `threads` threads
// (threads take whole chunks: the bits do not depend on the thread count).
class RelationScorer {
 public:
  RelationScorer(const FieldDecoders& dec, const QueryPoint& query, QueryRole role, const RelationTerms& terms, float temperature);
  // Scores n points: point k has its latent at features + stride * i and its world position at positions + 3 * i,
  // i = index ? index[k] : k; out[k] receives its relevancy.
  void score(size_t n, const float* features, size_t stride, const float* positions, const size_t* index, float* out,
             unsigned threads = 0) const;
  // The decoder's raw outputs for the points (the conditioned design's head features, D per point) into out.
  void headOutputs(size_t n, const float* features, size_t stride, const float* positions, float* out, unsigned threads = 0) const;

 private:
  const FieldDecoders* dec_;
  template <class Sink>
  void forChunks(size_t n, const float* features, size_t stride, const float* positions, const size_t* index, unsigned threads,
                 Sink sink) const;
  Mlp folded_;                               // inputs: the point's latent (C), then its normalized position (3)
  Eigen::MatrixXf positivesT_, negativesT_;  // rows: the terms' directions
  float temperature_;
};

// The conditioned design: every Gaussian's head feature for the query (the Gaussian in the ray slot for role
// Subject, in the query slot for Object), rendered from the view's camera with `raster` (D channels), projected to
// the basis and scored; 0 on background.
std::vector<float> conditionedRelationRelevancy(SplatRasterizer& raster, GaussianDeviceArrays& dev, const GaussianModel& model,
                                                int shDegree, const glm::vec3& background, const FieldDecoders& dec, const FieldView& view,
                                                const QueryPoint& query, QueryRole role, const RelationTerms& terms, float temperature);

// The same relevancy for a batch of (ray, query) latent pairs (columns of the decoder input), for callers that
// build the inputs themselves (per-Gaussian scores, scene graphs).
std::vector<float> relationRelevancyOfInputs(const FieldDecoders& dec, const Eigen::MatrixXf& inputs, const RelationTerms& terms,
                                             float temperature);

}  // namespace splatrel
