#pragma once
// A 3D scene graph from a fitted field (`splatrel graph`): instances by clustering the Gaussians' instance
// embeddings with their positions, labels from the semantic head against a class vocabulary, and for every ordered
// instance pair the relationship head's predicate scores, aggregated as in RelationField (each instance in turn is
// the query, the head's features averaged over the other instance). docs/graphs.md has the rules.
#include <glm/glm.hpp>

#include <functional>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "engine/vulkan/vulkan_context.h"
#include "fields/field_query.h"
#include "fields/graph/graph_formats.h"
#include "fields/graph/instance_clusters.h"
#include "fields/graph/mask_association.h"
#include "fields/relation_field.h"
#include "fields/supervision/text_encoder.h"

namespace splatrel {

struct TeacherEvidence;

// Phrases with their embeddings (the field's text encoder).
struct Vocabulary {
  std::vector<std::string> names;
  std::vector<std::vector<float>> embeddings;
};
Vocabulary embedVocabulary(TextEncoder& encoder, const std::vector<std::string>& names);
// A vocabulary file: one phrase per line; blank lines and lines starting with '#' skipped; duplicates refused.
// Throws naming the file and line.
std::vector<std::string> readVocabularyFile(const std::string& path);

// A scene dataset's object classes (DATA/objects.json, in order of first appearance; empty when it has none).
std::vector<std::string> sceneClassVocabulary(const std::string& dataDir);
// A scene dataset's predicates (DATA/relationships.json "predicates", "none" first; empty when it has none).
std::vector<std::string> scenePredicateVocabulary(const std::string& dataDir);
// The predicates of the sets a field was trained on, "none" first (3DSSG's order: index 0 = none).
std::vector<std::string> trainedPredicateVocabulary(const FieldDecoders& dec);

struct GraphInstance {
  int id = 0;                                            // 1-based, by size (largest first)
  std::vector<uint32_t> gaussians;                       // ascending
  glm::vec3 centroid{0.0f}, boxMin{0.0f}, boxMax{0.0f};  // opacity-weighted centroid; box of the centers
  std::vector<std::pair<std::string, float>> tags;       // top classes with their softmax probability, best first
  std::vector<float> classProbs;                         // the softmax over the whole class vocabulary
  const std::string& label() const { return tags.front().first; }
  float labelScore() const { return tags.front().second; }
};

struct GraphOptions {
  ClusterOptions cluster;
  // Instances from the training views' masks (observeMasks, associateMasks) instead of the embedding modes of
  // `cluster`, whose radius then serves only contact and the class refinement; null: the modes.
  const MaskObservations* masks = nullptr;
  MaskAssociationOptions maskAssociation;
  bool splitByClass = false;       // parts also split where the Gaussians' nearest class changes (fragments at borders: off)
  bool refineByClass = true;       // Gaussians of another class than their instance's move to a touching instance of their class,
  float classRefineGap = 0.4f;     // where their cosine to it beats their instance's class by this much (docs/graphs.md)
  bool contactForSupport = true;   // segmentation: support and containment predicates need the instances to touch
  float answerFloor = 0.25f;       // segmentation: where no candidate passes edgeThreshold, the best one above this answers
  int topTags = 5;                 // tags kept per node
  float classTemperature = 10.0f;  // softmax temperature over the class vocabulary's cosines
  float edgeThreshold = 0.5f;      // an edge is kept where a predicate's relevancy passes this
  RelevancyOptions relevancy;      // the predicates' rule (vocabulary by default), temperature, negatives
  // Segmentation with the training views' teacher answers on these instances (teacher_evidence.h; null: the field
  // alone, with contact by distance): a pair's relevancy is fused with the views as the kept edges are
  // (edge_rules.h, `fieldViews` k), pairs no view saw together score 0, and contact is "seen together".
  const TeacherEvidence* evidence = nullptr;
  float fieldViews = 2.0f;
  // Which ordered pairs (subject, object) are scored; empty: all (segmentation asks for a few).
  std::function<bool(const GraphInstance& subject, const GraphInstance& object)> pairFilter;
};

struct GraphRelation {
  int subject = 0, object = 0;                            // instance ids
  std::vector<std::pair<std::string, float>> predicates;  // every predicate's relevancy, best first ("none" included)
  std::vector<std::pair<std::string, float>> kept;        // the edges the graph keeps (keepEdgesAbove, keepEdges), best first
};

struct PredictedGraph {
  std::vector<GraphInstance> instances;
  std::vector<int> gaussianInstance;  // per Gaussian: its instance id, 0 for none
  std::vector<GraphRelation> pairs;   // every ordered pair of distinct instances
  float clusterRadius = 0.0f;
  double seconds = 0.0;
  // The kept edges of pair (s, o).
  const std::vector<std::pair<std::string, float>>& edgesOf(const GraphRelation& r) const { return r.kept; }
};

// The plain rule: every pair keeps its predicates other than "none" above `threshold` (what buildSceneGraph and the
// baselines start with; keepEdges in edge_rules.h is the graph's default).
void keepEdgesAbove(PredictedGraph& g, float threshold);

// The instances' ids, in order.
std::vector<int> instanceIdsOf(const PredictedGraph& g);

// Per-Gaussian latents lifted from renders: each Gaussian's latent replaced by the mean of the rendered latents at
// its center's pixel over the views where it lies on the visible surface (|z - rendered depth| <= 2 cm + 5% of z,
// alpha >= 0.5); Gaussians seen in none keep their own. What the losses supervise are rendered latents (blends),
// so these are what the heads decode reliably (docs/graphs.md measures both). `seen` (optional) receives the
// views per Gaussian.
std::vector<float> liftedLatents(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                                 const std::vector<View>& views, std::vector<uint16_t>* seen = nullptr);

// An instance as a query of the relationship head: its opacity-weighted mean latent, at its Gaussian nearest to its
// centroid (`latents`: N x C, the model's features or lifted ones).
QueryPoint instanceQuery(const GraphInstance& instance, const GaussianModel& model, const std::vector<float>& latents);

// At most `max` of `views`, evenly spaced: enough for the lifted latents' means (docs/graphs.md measures it).
std::vector<View> liftingViews(const std::vector<View>& views, size_t max = 16);

// Builds the graph. `classes` labels the instances (needs the semantic head); `predicates` are scored for every
// pair (the canonical negatives of options.relevancy are embedded with `encoder`). `latents` (N x C, optional)
// stand in for the model's features (liftedLatents).
PredictedGraph buildSceneGraph(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& encoder, const Vocabulary& classes,
                               const Vocabulary& predicates, const GraphOptions& options, const std::vector<float>* latents = nullptr);

// The graph's kept edges and instances as the exchange files take them (graph_formats.h: scene_graph.json,
// ConceptGraphs' objects and relations, 3DSSG's relationships.json). `rule` names what kept the edges (their reason).
GraphExport graphExport(const PredictedGraph& g, const std::vector<std::string>& predicates, const std::string& scan, float threshold,
                        const std::string& rule);

}  // namespace splatrel
