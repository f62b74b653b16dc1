#pragma once
// Relationship-guided instance segmentation (`splatrel segment`): "the picture standing on the shelf" -> the
// instances of class picture whose relation "standing on" to an instance of class shelf passes the threshold;
// "the saucer the cup is standing on" -> the saucers some cup stands on. docs/graphs.md says what the parser
// understands.
#include <memory>
#include <string>
#include <vector>

#include "fields/graph/scene_graph_builder.h"
#include "fields/supervision/class_match.h"

namespace splatrel {

// A query read as "SUBJECT RELATION OBJECT" with one side asked for: `answer` Subject for "the cup on the table"
// (the cups), Object for "the table the cup is standing on" or "what is the cup standing on" (the tables).
struct RelationQueryText {
  std::string text;
  std::string subject;                    // the relation's subject noun; empty: open ("what stands on the table")
  std::string predicateText;              // the words taken as the relation
  std::vector<std::string> predicates;    // vocabulary predicates they stand for (an alias may stand for several)
  std::string object;                     // the relation's object noun; empty: open ("what is the lamp standing on")
  float predicateScore = 0;               // cosine of the relation words to the chosen predicate (1 for an alias)
  QueryRole answer = QueryRole::Subject;  // the side of the relation the answer is
  bool otherPartner = false;              // "the cup higher than the other cup": the partner is another instance
  const std::string& answerNoun() const { return answer == QueryRole::Subject ? subject : object; }
  const std::string& partnerNoun() const { return answer == QueryRole::Subject ? object : subject; }
};

// Parses TEXT into subject, relation and object against the predicate vocabulary. The relation is the span of
// words best matched to a predicate, by text embedding (the best cosine, at least 0.5) or by an alias ("on":
// standing on, lying on, hanging on; "in": inside, standing in; "under", "below": lower than; "above", "over":
// higher than; "near", "next to", "beside": close by; docs/graphs.md lists them). With words after it the answer
// is its subject ("the cup that is on the table", "what stands on the table"); ending the text, its object, named
// before the subject ("the saucer the cup is standing on", "which table is the lamp on") or open ("what is the
// lamp standing on"). "the other cup" names the partner. Throws with a message naming the text and the problem:
// no relation, a missing noun, negation, several relations or nouns ("and"), directions, "on which" clauses.
RelationQueryText parseRelationQuery(const std::string& text, TextEncoder& encoder, const Vocabulary& predicates);

// The class a query's noun took.
struct NounMatch {
  ClassMatch match;
  std::string noun;       // as the query wrote it
  std::string singular;   // the singular taken for a plural ("cups" -> "cup"); empty when the noun was taken as written
  std::string described;  // "cup", "cups -> cup", "saucer -> plate 0.81"
};

// The class for a query noun: its own name; else the singular of a plural (the last word's -s, -es, -ies -> y,
// -ves -> f / fe) where it is a class's name; else the nearest class of the noun or of those singulars by
// matchClass (class_match.h: the wordnet encoder where WordNet is installed, else `encoder`), the more similar.
// Throws naming the noun and the classes when none is near enough.
NounMatch matchQueryNoun(const std::string& noun, TextEncoder& encoder, const std::vector<std::string>& classes);

struct SegmentCandidate {
  int instance = 0;
  std::string label;
  float score = 0;     // the best mean relevancy over the partner instances and the query's predicates
  int bestObject = 0;  // the partner instance giving it: the relation's object, or its subject when the answer is the object
  bool kept = false;   // an answer: the score passes the threshold, or it is the best one above the floor (below)
};

// What makes a candidate an answer.
struct AnswerRule {
  float threshold = 0.5f;  // a candidate whose best partner's relevancy passes this answers
  // A query names something that exists ("the cup standing on the saucer" says a cup stands on a saucer): where no
  // candidate passes the threshold, the best one answers if it passes this floor (flagged `belowThreshold`); the
  // floor keeps the answer empty where every candidate's evidence speaks against the relation. >= threshold: off.
  float floor = 0.25f;
  bool contactForSupport = true;  // support and containment predicates need the instances to touch
};

struct SegmentResult {
  RelationQueryText query;
  std::string subjectClass, objectClass;     // the vocabulary classes the nouns matched ("" for an open side)
  std::string subjectMatch, objectMatch;     // how: "saucer -> plate 0.81", "cups -> cup", or the class alone for its own name
  std::vector<int> objectInstances;          // the instances of the object class (every one not of the subject class when open)
  std::vector<int> partnerInstances;         // the other side's: objectInstances, or the subject's when the answer is the object
  std::vector<SegmentCandidate> candidates;  // best score first
  std::vector<int> kept;                     // instance ids kept
  bool belowThreshold = false;               // the answer is the best candidate, below the threshold and above the floor
  PredictedGraph graph;                      // segmentByRelation: its instances, and the pairs scored for the query
};

// What answering needs of the field besides the graph's labels and boxes (the relationship head in
// segmentInstances; a table in tests).
class InstanceRelations {
 public:
  virtual ~InstanceRelations() = default;
  // The mean relevancy (opacity weights) over the Gaussians of instance `other` of the predicate with instance
  // `query` as the head's query in `role`: role Subject "query <predicate> other", role Object "other <predicate>
  // query".
  virtual float relevancy(int query, QueryRole role, const std::string& predicate, int other) = 0;
  // Some Gaussian of one lies within the graph's cluster radius of one of the other's.
  virtual bool touching(int a, int b) = 0;
};

// The answer from `relations`: candidates are the instances of the answer's class (every instance not of the
// partner's class when open), partners those of the other noun's; the subject of each pair is the head's query.
// A candidate is an answer when a partner's relevancy passes the rule's threshold, else the best one above its
// floor. For support and containment predicates (`contactForSupport`) a pair counts only where the subject, or one
// of its parts, touches the object; and for support a subject is not on its own part, nor on anything it holds as
// a part (docs/graphs.md).
SegmentResult answerRelationQuery(const PredictedGraph& graph, InstanceRelations& relations, TextEncoder& encoder,
                                  const Vocabulary& classes, const Vocabulary& predicates, const std::string& text, const AnswerRule& rule);

// The relationship head on the graph's Gaussians (the field's side of segmentInstances), each (query instance,
// role, predicate) scored once and kept: one for all the queries asked of one graph (eval --graph --queries, the
// viewer). It holds references to every argument, which must outlive it.
std::unique_ptr<InstanceRelations> fieldInstanceRelations(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model,
                                                          const std::vector<float>& latents, TextEncoder& encoder,
                                                          const Vocabulary& predicates, const GraphOptions& options);

// The answer among the instances of a graph already built (its pairs are not needed): what eval --graph --queries
// uses. `latents`: the ones the graph was built from. `field`: a fieldInstanceRelations of the same graph and
// arguments, kept across queries (null: one for this query).
SegmentResult segmentInstances(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model,
                               const std::vector<float>& latents, TextEncoder& encoder, const Vocabulary& classes,
                               const Vocabulary& predicates, const std::string& text, const GraphOptions& options,
                               InstanceRelations* field = nullptr);

// The graph's instances (buildSceneGraph without pairs), then segmentInstances.
SegmentResult segmentByRelation(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& encoder, const Vocabulary& classes,
                                const Vocabulary& predicates, const std::string& text, GraphOptions options,
                                const std::vector<float>* latents = nullptr);

}  // namespace splatrel
