#pragma once
// What the training views' teacher answers say about a graph's instances: each view's marks lifted onto the
// instances through the mask observations (the Gaussians a mark covers vote their instance), then per instance
// the classes the teacher named and per ordered pair the views that saw both and what each answered. The 2D
// baselines are built from it, and the graph's edge rule is calibrated on it (docs/graphs.md).
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "fields/graph/mask_association.h"
#include "fields/supervision/relationship_store.h"
#include "fields/supervision/text_encoder.h"

namespace splatrel {

struct Vocabulary;

struct PairEvidence {
  int views = 0;              // training views where both instances hold a mark the view's answer relates to something
  int emptyViews = 0;         // ... whose answer relates them by nothing
  std::vector<int> answered;  // per vocabulary predicate: views whose answer holds it
  std::vector<int> first;     // the vocabulary predicates of the first such view's answer (store order)
};

struct TeacherEvidence {
  std::vector<int> instanceIds;                             // the instances, in the order of the rows below
  std::vector<std::vector<double>> classVotes;              // per instance, per vocabulary class: marks named so
  std::map<std::pair<size_t, size_t>, PairEvidence> pairs;  // (subject row, object row) -> evidence; absent: never seen together
  int views = 0;                                            // views with both observations and a store image
  const PairEvidence* find(size_t subject, size_t object) const {
    auto it = pairs.find({subject, object});
    return it == pairs.end() ? nullptr : &it->second;
  }
};

// The field's score `rho` of vocabulary predicate `predicate` fused with the views that saw the pair: (views
// answering it + k rho) / (views seeing both + k), the field as a prior worth k views (edge_rules.h). 0 where no
// view saw the pair.
float fusedScore(const PairEvidence* e, size_t predicate, float rho, float k);

// `gaussianInstance`: per Gaussian its instance id (0 none); `instanceIds`: the ids, in row order. A view's mark
// belongs to the instance with most Gaussians in it (at least `minVotes`). The store's class names and predicates
// go to the nearest entries of `classes` / `predicates` by text embedding (cosine >= 0.5; predicates below are
// dropped). Views are matched to store images by frame stem (`supervisionFrames(dataDir)` order).
TeacherEvidence liftTeacherAnswers(const MaskObservations& obs, const std::vector<int>& gaussianInstance,
                                   const std::vector<int>& instanceIds, const RelationshipStore& store, const std::string& dataDir,
                                   TextEncoder& encoder, const Vocabulary& classes, const std::vector<std::string>& predicates,
                                   int minVotes = 3);

}  // namespace splatrel
