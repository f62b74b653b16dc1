#pragma once
// Scoring a predicted scene graph against a scene dataset's ground truth, after the 3DSSG protocol (object R@k,
// predicate R@k, triplet R@k per ground-truth edge). docs/graphs.md has the matching and scoring rules.
#include <map>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "fields/graph/scene_graph_builder.h"

namespace splatrel {

struct GroundTruthGraph {
  std::map<int, std::string> classOf;  // object id -> class
  struct Triple {
    int s = 0, o = 0;
    std::string predicate;
  };
  std::vector<Triple> triples;
};
// DATA/relationships.json (scans[0]); throws naming the file and field.
GroundTruthGraph loadGroundTruthGraph(const std::string& dataDir);

// The ground-truth object of every Gaussian: its center projected into each view of `views` with an instance and
// a depth map (transforms.json's instance_file_path, depth_file_path), counted where it lies on the visible
// surface (|z - depth| <= 2 cm + 5% of z); the object of the majority when it holds at least half of >= 2 votes,
// else 0.
std::vector<int> gaussianGroundTruth(const GaussianModel& model, const std::vector<View>& views, const std::string& dataDir);

struct GraphEvalOptions {
  int minGaussians = 10;  // ground-truth objects with fewer labelled Gaussians are not observable: left out
  double minIoU = 0.25;   // a ground-truth object's match: the instance of highest Gaussian IoU (over labelled Gaussians), at least this
  std::vector<int> objectK{5, 10}, predicateK{3, 5}, tripletK{50, 100};
};

struct RecallRow {
  int total = 0;
  std::map<int, int> hits;  // k -> hits
  double at(int k) const { return total ? double(hits.count(k) ? hits.at(k) : 0) / double(total) : 0.0; }
};

// Kept edges against the ground truth: an edge (s, p, o) is correct where both instances are matched and the
// ground truth holds (object of s, object of o, p); an edge touching an unmatched instance is wrong.
struct EdgeRow {
  int kept = 0, correct = 0;
  int truth = 0;  // ground-truth relationships between observable objects (of this predicate, per predicate)
  double precision() const { return kept ? double(correct) / double(kept) : 0.0; }
  double ratio() const { return truth ? double(kept) / double(truth) : 0.0; }  // kept edges / ground-truth relationships
};

struct GraphEvalResult {
  int objects = 0, observable = 0, matched = 0;  // ground-truth objects: all, observable, matched
  int triples = 0, triplesObservable = 0, triplesMatched = 0;
  RecallRow object, predicate, triplet;
  std::map<std::string, RecallRow> predicatePer, tripletPer;  // per ground-truth predicate
  int instances = 0;
  double instanceRatio = 0;  // instances / observable objects
  EdgeRow edges;
  std::map<std::string, EdgeRow> edgesPer;  // per predicate kept or in the ground truth
  std::map<int, int> matchOf;               // ground-truth object -> instance id (observable and matched ones)
  struct Unmatched {
    int object = 0;
    size_t gaussians = 0;      // labelled with it
    int bestInstance = 0;      // the instance holding most of them (0: none)
    double iou = 0;            // with that instance
    int instanceMajority = 0;  // the object most of that instance's Gaussians belong to
  };
  std::vector<Unmatched> unmatched;            // observable objects without a match, and why
  std::vector<std::string> missingPredicates;  // ground-truth predicates not in the predicate vocabulary
  std::vector<std::string> missingClasses;     // ground-truth classes not in the class vocabulary
};

// Scores `g` (built with `classes` and `predicates`) against `gt`, the Gaussians' ground truth from
// gaussianGroundTruth.
GraphEvalResult evaluateGraph(const PredictedGraph& g, const std::vector<std::string>& classes, const std::vector<std::string>& predicates,
                              const GroundTruthGraph& gt, const std::vector<int>& gaussianTruth, const GraphEvalOptions& options = {});

// Relationship-guided segmentation queries with their ground-truth answers (object ids): a JSON file
// {"scene": NAME, "queries": [{"text": "the cup standing on the table", "answers": [13]}, ...]}. Throws naming the
// file and the query.
struct SegmentationQuery {
  std::string text;
  std::vector<int> answers;
};
std::vector<SegmentationQuery> loadSegmentationQueries(const std::string& path);
// The file's "negatives": queries with no true answer in the scene (what the answer rules must leave empty), each a
// non-empty text; none where the file has no such list.
std::vector<std::string> loadNegativeQueries(const std::string& path);

struct SegmentationScore {
  std::string text, error;     // error: the query could not be answered (its text or nouns did not parse)
  std::vector<int> answers;    // ground-truth objects
  std::vector<int> instances;  // the instances answered
  std::vector<int> objects;    // the objects they are (each instance's majority object; 0 for none)
  double iou = 0;              // Gaussians answered vs Gaussians of the answers (ground-truth labels)
  bool correct = false;        // the objects answered are exactly the answers
  // Answers no instance holds: "34 unobservable (3 labelled Gaussians)" (fewer than the protocol's minGaussians),
  // "25 in no instance of its own" (no instance is at least half it). Empty: every answer has an instance.
  std::vector<std::string> unreachable;
};
struct SegmentationEval {
  std::vector<SegmentationScore> queries;
  double accuracy = 0, meanIoU = 0;
  // Over the queries whose answers all have an instance: what the answering rules got right where the instances
  // allowed it (the rest are the instances' or the views' misses).
  int reachable = 0;
  double reachableAccuracy = 0;
};
// Scores answered instance sets against the answers: `answered[k]` are the instance ids answering query k.
SegmentationEval evaluateSegmentation(const PredictedGraph& g, const std::vector<int>& gaussianTruth,
                                      const std::vector<SegmentationQuery>& queries, const std::vector<std::vector<int>>& answered,
                                      const std::vector<std::string>& errors, const GraphEvalOptions& options = {});

}  // namespace splatrel
