#pragma once
// Relationship-guided instance segmentation (`splatrel segment`): "the picture standing on the shelf" -> the
// instances of class picture whose relation "standing on" to an instance of class shelf passes the threshold.
// docs/graphs.md says what the parser understands.
#include <string>
#include <vector>

#include "fields/graph/scene_graph_builder.h"

namespace splatrel {

struct RelationQueryText {
  std::string text;
  std::string subject;                  // noun phrase; empty: any instance ("what hangs on the wall")
  std::string predicateText;            // the words taken as the relation
  std::vector<std::string> predicates;  // vocabulary predicates they stand for (an alias may stand for several)
  std::string object;                   // noun phrase
  float predicateScore = 0;             // cosine of the relation words to the chosen predicate (1 for an alias)
};

// Parses TEXT into subject, relation and object against the predicate vocabulary: every split into
// [subject] relation object is tried; the relation words are matched to the vocabulary's predicates by text
// embedding (the best cosine, at least 0.5) or by an alias ("on": standing on, lying on, hanging on; "in":
// inside, standing in; "under", "below": lower than; "above", "over": higher than; "near", "next to", "beside":
// close by). Leading "the", "a", "an", "all", "which", "what", "that", "is", "are" and the object's article are
// dropped; "what ..." / "which ..." leave the subject open. Throws with a message naming what is missing.
RelationQueryText parseRelationQuery(const std::string& text, TextEncoder& encoder, const Vocabulary& predicates);

struct SegmentCandidate {
  int instance = 0;
  std::string label;
  float score = 0;       // the best mean relevancy of an object instance, over the query's predicates
  int bestObject = 0;    // the object instance giving it
  bool kept = false;     // the score passes the threshold
};

struct SegmentResult {
  RelationQueryText query;
  std::string subjectClass, objectClass;  // the vocabulary classes the nouns matched ("" for an open subject)
  std::string subjectMatch, objectMatch;  // how: "saucer -> plate 0.81", or the class alone for its own name
  std::vector<int> objectInstances;
  std::vector<SegmentCandidate> candidates;  // best score first
  std::vector<int> kept;                     // instance ids kept
  PredictedGraph graph;                      // segmentByRelation: its instances, and the pairs scored for the query
};

// The answer among the instances of a graph already built (its pairs are not needed): what eval --graph --queries
// uses. `latents`: the ones the graph was built from.
SegmentResult segmentInstances(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model, const std::vector<float>& latents,
                               TextEncoder& encoder, const Vocabulary& classes, const Vocabulary& predicates, const std::string& text,
                               const GraphOptions& options);

// The nouns are matched to the class vocabulary by matchClass (class_match.h: the nearest class when near
// enough, with the wordnet encoder where WordNet is installed, else the run's; else an error naming the noun and
// the classes); subject candidates are the instances labelled with the subject class (every instance but the
// objects when open), object instances those labelled with the object class. For each candidate as the query,
// the relevancy of every object instance's Gaussians for the query's predicates; the candidate is an answer when
// an object instance's mean relevancy passes the threshold.
SegmentResult segmentByRelation(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& encoder, const Vocabulary& classes,
                                const Vocabulary& predicates, const std::string& text, GraphOptions options,
                                const std::vector<float>* latents = nullptr);

}  // namespace splatrel
