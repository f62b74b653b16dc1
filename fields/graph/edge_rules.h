#pragma once
// Which predicates of each instance pair a scene graph keeps as edges. The relationship head's scores rank a
// pair's predicates well but are not calibrated across pairs (a table leg "part of" a cup scores as high as it
// "part of" the table), so the kept edges fuse them with what the training views' teacher said about the pair,
// then make the graph consistent. docs/graphs.md ("Kept edges") has the rules and their measurements.
#include <string>
#include <vector>

#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/teacher_evidence.h"

namespace splatrel {

struct EdgeRuleOptions {
  float threshold = 0.5f;   // a predicate is kept where its fused score reaches this
  float fieldViews = 2.0f;  // the field's score weighs as much as this many teacher views of the pair
  bool consistency = true;  // the rules below; off: the fused scores alone
};

// What the rules took out (counts of edges), for graph.json and the docs.
struct EdgeRuleReport {
  int unseenPairs = 0;  // field scores above the threshold on pairs no training view saw together (not kept)
  int fused = 0;        // edges the fused scores kept, before the consistency rules
  int sameAsAcrossClasses = 0;
  int comparativeConflicts = 0;
  int supportCycles = 0;
  int supportOnOwnPart = 0;
  int kept = 0;
};

// Fused score of predicate p of the ordered pair (s, o): (views answering p + k rho) / (views seeing both + k),
// k = fieldViews, rho the field's score: the field as a prior worth k views, the teacher's views as evidence. A pair
// no view saw together keeps nothing: the head was never supervised on it, and there its scores are noise (measured
// on the lounge: 1 of 1240 such edges above 0.5 right). Then, with `consistency`:
// - "same as" only between instances of one label;
// - comparatives antisymmetric: of "s bigger than o", "o bigger than s" and "s smaller than o" (and the same for
//   higher / lower than) the strongest stands;
// - support ("standing on", "lying on", "hanging on", "standing in", "inside", "attached to") and "part of" form no
//   cycle (the weakest edge of each goes), and nothing is supported by its own part (s on o where o part of s).
// Sets every pair's `kept` (best first) and returns the counts. `evidence` rows are the graph's instances.
EdgeRuleReport keepEdges(PredictedGraph& g, const TeacherEvidence& evidence, const std::vector<std::string>& predicates,
                         const EdgeRuleOptions& options = {});

// The graph with every pair's predicates scored by the fused rule above (best first) instead of the field alone;
// a pair no view saw together keeps the field's scores. Labels, instances and kept edges are g's. What eval --graph
// ranks as "field + views": the scores behind the kept edges, against the field's own and the views' alone.
PredictedGraph withFusedScores(const PredictedGraph& g, const TeacherEvidence& evidence, const std::vector<std::string>& predicates,
                               float fieldViews);

// The labels by the same rule: class c of an instance scores (marks the teacher named c + k p_c) / (its named marks
// + k), p the field's class probabilities, k = fieldViews; an instance no view named keeps the field's. Small
// objects beside a larger one of another class (a saucer under a cup) have latents their neighbour's pull, while
// the views that mark them say what they are. Rewrites each instance's classProbs and tags (as many as it had);
// returns the instances whose label changed. `evidence` rows are the graph's instances; `classes` the vocabulary
// the evidence and the graph were built with.
int fuseLabels(PredictedGraph& g, const TeacherEvidence& evidence, const std::vector<std::string>& classes, float fieldViews);

}  // namespace splatrel
