// The scene-graph protocol on hand-built graphs: matching, the kept edges' precision, the instance and edge ratios.
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "fields/graph/graph_eval.h"

using namespace splatrel;

namespace {
// Ground truth: 1 table, 2 cup, 3 floor, 4 lamp, 5 book (5 labelled Gaussians: not observable).
// Instances: 1 floor (40), 2 table (25 of its 30), 3 cup (12), 4 a fragment of the table (5: not its match),
// 5 Gaussians of no object (10). The lamp and the book are in no instance.
struct Fixture {
  std::vector<std::string> classes{"table", "cup", "floor", "lamp", "book"};
  std::vector<std::string> predicates{"none", "standing on", "close by", "hanging on"};
  GroundTruthGraph gt;
  std::vector<int> truth;
  PredictedGraph g;
  Fixture() {
    gt.classOf = {{1, "table"}, {2, "cup"}, {3, "floor"}, {4, "lamp"}, {5, "book"}};
    gt.triples = {{1, 3, "standing on"}, {2, 1, "standing on"}, {4, 1, "standing on"}, {2, 4, "close by"},
                  {5, 1, "lying on"},    {2, 1, "standing on"}};  // a duplicate counts once among the edges' ground truth
    auto add = [&](int object, int instance, int n) {
      for (int k = 0; k < n; ++k) truth.push_back(object), g.gaussianInstance.push_back(instance);
    };
    add(3, 1, 40), add(1, 2, 25), add(1, 4, 5), add(2, 3, 12), add(4, 0, 15), add(5, 0, 5), add(0, 5, 10);
    for (int id = 1; id <= 5; ++id) {
      GraphInstance inst;
      inst.id = id;
      for (uint32_t i = 0; i < g.gaussianInstance.size(); ++i)
        if (g.gaussianInstance[i] == id) inst.gaussians.push_back(i);
      const int cls = id == 1 ? 2 : id == 3 ? 1 : 0;  // floor, cup, else table
      inst.classProbs.assign(classes.size(), 0.05f);
      inst.classProbs[size_t(cls)] = 0.8f;
      inst.tags = {{classes[size_t(cls)], 0.8f}};
      g.instances.push_back(inst);
    }
    // Predicates best first, as buildSceneGraph lists them.
    auto pair = [&](int s, int o, std::vector<std::pair<std::string, float>> p) { g.pairs.push_back({s, o, std::move(p), {}}); };
    pair(2, 1, {{"standing on", 0.9f}, {"none", 0.2f}, {"close by", 0.1f}, {"hanging on", 0.0f}});  // table on floor: right
    pair(3, 2, {{"standing on", 0.8f}, {"close by", 0.6f}, {"none", 0.1f}, {"hanging on", 0.0f}});  // cup on table right, close by wrong
    pair(1, 2, {{"standing on", 0.7f}, {"none", 0.3f}, {"close by", 0.2f}, {"hanging on", 0.0f}});  // floor on table: reversed, wrong
    pair(4, 1, {{"standing on", 0.9f}, {"none", 0.1f}, {"close by", 0.0f}, {"hanging on", 0.0f}});  // the fragment: unmatched, wrong
    pair(5, 1, {{"hanging on", 0.7f}, {"none", 0.3f}, {"close by", 0.0f}, {"standing on", 0.0f}});  // no object: wrong
    pair(2, 3, {{"none", 0.9f}, {"close by", 0.3f}, {"standing on", 0.1f}, {"hanging on", 0.0f}});  // "none" is no edge
    pair(1, 3, {{"standing on", 0.5f}, {"none", 0.5f}, {"close by", 0.0f}, {"hanging on", 0.0f}});  // at the threshold: not kept
    keepEdgesAbove(g, 0.5f);
  }
};
}  // namespace

TEST_CASE("graph eval: edge precision, instance and edge ratios on a hand-built graph", "[graph]") {
  const Fixture f;
  const GraphEvalResult r = evaluateGraph(f.g, f.classes, f.predicates, f.gt, f.truth);
  CHECK(r.observable == 4);
  CHECK(r.matched == 3);
  CHECK(r.matchOf.at(1) == 2);
  CHECK(r.matchOf.at(2) == 3);
  CHECK(r.matchOf.at(3) == 1);
  CHECK(r.instances == 5);
  CHECK(r.instanceRatio == Approx(5.0 / 4.0));
  // Kept: 2->1 on, 3->2 on (right); 3->2 close by, 1->2 on, 4->1 on, 5->1 hanging on (wrong).
  CHECK(r.edges.kept == 6);
  CHECK(r.edges.correct == 2);
  CHECK(r.edges.truth == 4);  // the book's edge is not observable, the duplicate counts once
  CHECK(r.edges.precision() == Approx(2.0 / 6.0));
  CHECK(r.edges.ratio() == Approx(6.0 / 4.0));
  const EdgeRow& on = r.edgesPer.at("standing on");
  CHECK(on.kept == 4);
  CHECK(on.correct == 2);
  CHECK(on.truth == 3);
  CHECK(on.precision() == Approx(0.5));
  CHECK(on.ratio() == Approx(4.0 / 3.0));
  const EdgeRow& close = r.edgesPer.at("close by");
  CHECK(close.kept == 1);
  CHECK(close.correct == 0);
  CHECK(close.truth == 1);
  const EdgeRow& hanging = r.edgesPer.at("hanging on");  // kept, in no ground truth
  CHECK(hanging.kept == 1);
  CHECK(hanging.truth == 0);
  CHECK(hanging.ratio() == 0.0);
  CHECK(r.edgesPer.count("none") == 0);
  CHECK(r.edgesPer.count("lying on") == 0);  // only the book's, not observable
  // The recalls count per ground-truth relationship (the duplicate included); the lamp's two miss.
  CHECK(r.predicate.total == 5);
  CHECK(r.predicate.at(3) == Approx(3.0 / 5.0));
}

TEST_CASE("graph eval: the kept edges are judged and a perfect graph scores precision 1", "[graph]") {
  Fixture f;
  keepEdgesAbove(f.g, 0.75f);
  GraphEvalResult r = evaluateGraph(f.g, f.classes, f.predicates, f.gt, f.truth);
  CHECK(r.edges.kept == 3);  // 2->1 on 0.9, 3->2 on 0.8, 4->1 on 0.9
  CHECK(r.edges.correct == 2);
  CHECK(r.edges.precision() == Approx(2.0 / 3.0));
  CHECK(r.edges.ratio() == Approx(3.0 / 4.0));
  // Only the right edges kept: precision 1, ratio 2 of 4.
  for (auto& p : f.g.pairs)
    if (!((p.subject == 2 && p.object == 1) || (p.subject == 3 && p.object == 2)))
      for (auto& [name, v] : p.predicates) v = name == "none" ? 1.0f : 0.0f;
    else
      for (auto& [name, v] : p.predicates) v = name == "standing on" ? 0.9f : 0.0f;
  keepEdgesAbove(f.g, 0.5f);
  r = evaluateGraph(f.g, f.classes, f.predicates, f.gt, f.truth);
  CHECK(r.edges.kept == 2);
  CHECK(r.edges.correct == 2);
  CHECK(r.edges.precision() == 1.0);
  CHECK(r.edges.ratio() == Approx(0.5));
  // No edges: precision 0 (nothing to divide), ratio 0.
  for (auto& p : f.g.pairs)
    for (auto& [name, v] : p.predicates) v = name == "none" ? 1.0f : 0.0f;
  keepEdgesAbove(f.g, 0.5f);
  r = evaluateGraph(f.g, f.classes, f.predicates, f.gt, f.truth);
  CHECK(r.edges.kept == 0);
  CHECK(r.edges.precision() == 0.0);
  CHECK(r.edges.ratio() == 0.0);
  CHECK(r.edges.truth == 4);
}

TEST_CASE("graph eval: Gaussians the ground truth cannot label are void on both sides of the IoU", "[graph]") {
  // A wall of 20 labelled Gaussians whose instance also holds 80 unlabelled ones (its back face, which no view sees):
  // matched (IoU 1 over the labelled), and a segmentation answer of that instance scores IoU 1.
  GroundTruthGraph gt;
  gt.classOf = {{1, "wall"}, {2, "picture"}};
  PredictedGraph g;
  std::vector<int> truth;
  auto add = [&](int object, int instance, int n) {
    for (int k = 0; k < n; ++k) truth.push_back(object), g.gaussianInstance.push_back(instance);
  };
  add(1, 1, 20), add(0, 1, 80), add(2, 2, 12), add(0, 0, 30);
  for (int id = 1; id <= 2; ++id) {
    GraphInstance inst;
    inst.id = id;
    for (uint32_t i = 0; i < g.gaussianInstance.size(); ++i)
      if (g.gaussianInstance[i] == id) inst.gaussians.push_back(i);
    inst.classProbs = {id == 1 ? 0.9f : 0.1f, id == 1 ? 0.1f : 0.9f};
    inst.tags = {{id == 1 ? "wall" : "picture", 0.9f}};
    g.instances.push_back(inst);
  }
  const GraphEvalResult r = evaluateGraph(g, {"wall", "picture"}, {"none", "hanging on"}, gt, truth);
  CHECK(r.matched == 2);
  CHECK(r.matchOf.at(1) == 1);
  CHECK(r.unmatched.empty());
  const SegmentationEval s = evaluateSegmentation(g, truth, {{"the wall", {1}}}, {{1}}, {""});
  CHECK(s.accuracy == 1.0);
  CHECK(s.meanIoU == Approx(1.0));
  // A wrong answer still costs: the picture's instance for the wall.
  const SegmentationEval w = evaluateSegmentation(g, truth, {{"the wall", {1}}}, {{2}}, {""});
  CHECK(w.accuracy == 0.0);
  CHECK(w.meanIoU == Approx(0.0));
}

TEST_CASE("segmentation eval: answers no instance can name are told apart, and scored apart", "[graph]") {
  // Objects: 1 (a wall, its own instance), 2 (a cup of 4 labelled Gaussians: unobservable), 3 (a saucer of 12, every
  // one in the wall's instance: observable but in no instance of its own).
  PredictedGraph g;
  std::vector<int> truth;
  auto add = [&](int object, int instance, int n) {
    for (int k = 0; k < n; ++k) truth.push_back(object), g.gaussianInstance.push_back(instance);
  };
  add(1, 1, 40), add(2, 0, 4), add(3, 1, 12);
  GraphInstance wall;
  wall.id = 1;
  for (uint32_t i = 0; i < g.gaussianInstance.size(); ++i)
    if (g.gaussianInstance[i] == 1) wall.gaussians.push_back(i);
  g.instances.push_back(wall);
  const std::vector<SegmentationQuery> queries{{"the wall", {1}}, {"the cup", {2}}, {"the saucer", {3}}, {"the cup and the wall", {1, 2}}};
  const SegmentationEval s = evaluateSegmentation(g, truth, queries, {{1}, {}, {1}, {1}}, {"", "", "", ""});
  REQUIRE(s.queries.size() == 4);
  CHECK(s.queries[0].unreachable.empty());
  REQUIRE(s.queries[1].unreachable.size() == 1);
  CHECK(s.queries[1].unreachable[0] == "2 unobservable (4 labelled Gaussians)");
  REQUIRE(s.queries[2].unreachable.size() == 1);
  CHECK(s.queries[2].unreachable[0] == "3 in no instance of its own");
  CHECK(s.queries[3].unreachable.size() == 1);
  // Every query counts in the accuracy; the reachable accuracy is over the wall's query alone.
  CHECK(s.accuracy == Approx(0.25));
  CHECK(s.reachable == 1);
  CHECK(s.reachableAccuracy == Approx(1.0));
  // The protocol's threshold decides what is observable.
  GraphEvalOptions o;
  o.minGaussians = 3;
  const SegmentationEval t = evaluateSegmentation(g, truth, queries, {{1}, {}, {1}, {1}}, {"", "", "", ""}, o);
  CHECK(t.queries[1].unreachable[0] == "2 in no instance of its own");
}
