#pragma once
// Scoring a fitted relationship field against a scene dataset's ground truth (relationships.json, instance maps).
#include <map>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "engine/vulkan/vulkan_context.h"
#include "fields/field_query.h"

namespace splatrel {

// One relation query of the protocol: a click on the most interior pixel of one instance of a ground-truth triple,
// the predicate asked in one role; the answer is the visible instance with the highest mean relevancy (the clicked
// instance excluded), a hit when it is one of the ground-truth answers.
struct RelationQueryScore {
  std::string view, predicate;
  QueryRole role = QueryRole::Subject;
  int clicked = 0;           // instance id clicked
  std::vector<int> answers;  // ground-truth answer ids (visible ones)
  int top = 0;               // the field's top instance
  double iou = 0;            // IoU of relevancy > threshold with the union of the answers' masks
  double precision = 0;      // share of the map (relevancy > threshold) on the answers (1 for an empty map)
  double recall = 0;         // share of the answers' pixels in the map
  bool hit = false;
  double chance = 0;  // hit@1 of a uniformly random pick among the candidates
};

struct PredicateScore {
  int queries = 0;
  double hitAt1 = 0, iou = 0, chance = 0, precision = 0, recall = 0;
};

struct FieldEvalResult {
  std::vector<RelationQueryScore> queries;
  std::map<std::string, PredicateScore> perPredicate;
  PredicateScore overall;
  // Semantic top-1: per visible instance of each view, the scene's class whose name is nearest to the instance's
  // mean semantic feature, against its true class (-1 when the field has no semantic head).
  int semanticInstances = 0;
  double semanticTop1 = -1, semanticChance = 0;
  std::map<std::string, std::pair<int, int>> semanticPerClass;  // class -> (correct, instances)
  // Instance separation: per view, k-means (k = the visible ground-truth instances, farthest-point start) of the
  // rendered, normalized instance embeddings of the foreground pixels, scored by the adjusted Rand index against
  // the instance map; the mean over views.
  double instanceAri = 0;
  int instanceViews = 0;
  double seconds = 0;
};

// The relation-query protocol over `views` (held-out views of a scene dataset at `dataDir`): for every
// ground-truth triple (s, p, o) with s and o both covering >= minVisible of a view's pixels, a click on s asked
// p in role Subject (answers: every visible o' with (s, p, o')), and a click on o asked p in role Object
// (answers: every visible s' with (s', p, o)); each (view, clicked instance, predicate, role) once.
FieldEvalResult evaluateRelationQueries(VulkanContext& ctx, const GaussianModel& model, int shDegree, const FieldDecoders& dec,
                                        TextEncoder& encoder, const std::vector<View>& views, const std::string& dataDir,
                                        const glm::vec3& background, const RelevancyOptions& ro, float minVisible = 0.01f);

// Adjusted Rand index of two labelings of the same items.
double adjustedRandIndex(const std::vector<int>& a, const std::vector<int>& b);

// True when `dataDir` holds the ground truth the protocol needs (relationships.json and instance maps).
bool hasSceneGroundTruth(const std::string& dataDir);

}  // namespace splatrel
