// The graph's kept edges (fields/graph/edge_rules.h) on hand-built graphs and teacher evidence: the fused score,
// pairs never seen together, and each consistency rule.
#include <catch2/catch.hpp>

#include <algorithm>
#include <string>
#include <vector>

#include "fields/graph/edge_rules.h"

using namespace splatrel;

namespace {
const std::vector<std::string> kPredicates{"none", "standing on", "part of", "same as", "bigger than", "smaller than", "close by"};

struct Fixture {
  PredictedGraph g;
  TeacherEvidence ev;
  // Instances 1..n with labels.
  explicit Fixture(const std::vector<std::string>& labels) {
    for (size_t k = 0; k < labels.size(); ++k) {
      GraphInstance inst;
      inst.id = int(k) + 1;
      inst.tags = {{labels[k], 0.9f}};
      g.instances.push_back(inst);
      ev.instanceIds.push_back(inst.id);
    }
  }
  // The field's scores of (s, o): every predicate 0 but those given.
  void field(int s, int o, const std::vector<std::pair<std::string, float>>& scores) {
    GraphRelation r;
    r.subject = s, r.object = o;
    for (const auto& p : kPredicates) {
      float v = 0.0f;
      for (const auto& [q, x] : scores)
        if (q == p) v = x;
      r.predicates.push_back({p, v});
    }
    g.pairs.push_back(r);
  }
  // `views` views saw (s, o) together; `answered` of them answered each predicate given.
  void seen(int s, int o, int views, const std::vector<std::pair<std::string, int>>& answered) {
    PairEvidence e;
    e.views = views;
    e.answered.assign(kPredicates.size(), 0);
    int related = 0;
    for (const auto& [p, n] : answered) {
      for (size_t i = 0; i < kPredicates.size(); ++i)
        if (kPredicates[i] == p) e.answered[i] = n;
      related = std::max(related, n);
    }
    e.emptyViews = views - related;
    ev.pairs[{size_t(s - 1), size_t(o - 1)}] = e;
  }
  std::vector<std::string> kept(int s, int o) const {
    std::vector<std::string> out;
    for (const auto& r : g.pairs)
      if (r.subject == s && r.object == o)
        for (const auto& [p, v] : r.kept) out.push_back(p);
    return out;
  }
  float keptScore(int s, int o, const std::string& p) const {
    for (const auto& r : g.pairs)
      if (r.subject == s && r.object == o)
        for (const auto& [q, v] : r.kept)
          if (q == p) return v;
    return -1.0f;
  }
};
using Names = std::vector<std::string>;
}  // namespace

TEST_CASE("edge rules: the fused score weighs the field as k views beside the teacher's", "[graph]") {
  Fixture f({"cup", "table", "lamp"});
  f.field(1, 2, {{"standing on", 0.6f}, {"close by", 0.9f}});
  f.seen(1, 2, 4, {{"standing on", 3}});  // standing on (3 + 2 x 0.6) / 6 = 0.7; close by (0 + 1.8) / 6 = 0.3
  f.field(1, 3, {{"close by", 0.95f}});   // never seen together: not kept, whatever the field says
  f.field(3, 1, {{"close by", 0.2f}});
  f.seen(3, 1, 2, {{"close by", 1}});  // (1 + 0.4) / 4 = 0.35
  EdgeRuleOptions o;
  const EdgeRuleReport rep = keepEdges(f.g, f.ev, kPredicates, o);
  CHECK(f.kept(1, 2) == Names{"standing on"});
  CHECK(f.keptScore(1, 2, "standing on") == Approx(0.7f));
  CHECK(f.kept(1, 3).empty());
  CHECK(f.kept(3, 1).empty());
  CHECK(rep.unseenPairs == 1);
  CHECK(rep.fused == 1);
  CHECK(rep.kept == 1);
  // k = 0: the teacher's share alone (3 / 4); a large k: the field's score.
  o.fieldViews = 0.0f;
  keepEdges(f.g, f.ev, kPredicates, o);
  CHECK(f.keptScore(1, 2, "standing on") == Approx(0.75f));
  o.fieldViews = 1000.0f;
  keepEdges(f.g, f.ev, kPredicates, o);
  CHECK(f.kept(1, 2) == Names{"close by", "standing on"});
}

TEST_CASE("edge rules: same as only within a label, comparatives one way", "[graph]") {
  Fixture f({"cup", "cup", "table"});
  f.field(1, 2, {{"same as", 0.9f}, {"bigger than", 0.6f}});
  f.seen(1, 2, 2, {{"same as", 2}, {"bigger than", 1}});  // bigger (1 + 1.2) / 4 = 0.55
  f.field(2, 1, {{"same as", 0.9f}, {"bigger than", 0.9f}});
  f.seen(2, 1, 2, {{"same as", 2}, {"bigger than", 1}});  // bigger (1 + 1.8) / 4 = 0.7: this way wins
  f.field(1, 3, {{"same as", 0.9f}, {"smaller than", 0.8f}});
  f.seen(1, 3, 2, {{"same as", 1}, {"smaller than", 2}});  // a cup "same as" the table: dropped
  f.field(3, 1, {{"smaller than", 0.7f}});
  f.seen(3, 1, 2, {{"smaller than", 1}});  // (1 + 1.4) / 4 = 0.6 "table smaller than cup" loses to 0.9
  EdgeRuleOptions o;
  EdgeRuleReport rep = keepEdges(f.g, f.ev, kPredicates, o);
  CHECK(f.kept(1, 2) == Names{"same as"});
  CHECK(f.kept(2, 1) == Names{"same as", "bigger than"});
  CHECK(f.kept(1, 3) == Names{"smaller than"});
  CHECK(f.kept(3, 1).empty());
  CHECK(rep.sameAsAcrossClasses == 1);
  CHECK(rep.comparativeConflicts == 2);
  // Without the rules every fused edge stays.
  o.consistency = false;
  rep = keepEdges(f.g, f.ev, kPredicates, o);
  CHECK(f.kept(1, 3) == Names{"smaller than", "same as"});
  CHECK(f.kept(3, 1) == Names{"smaller than"});
  CHECK(rep.kept == rep.fused);
}

TEST_CASE("edge rules: support is acyclic and nothing stands on its own part", "[graph]") {
  Fixture f({"table", "table leg", "cup", "plate"});
  f.field(1, 2, {{"standing on", 0.9f}});  // the table on its leg, which is part of it: dropped
  f.seen(1, 2, 3, {{"standing on", 3}});
  f.field(2, 1, {{"part of", 0.8f}});
  f.seen(2, 1, 3, {{"part of", 3}});
  f.field(3, 4, {{"standing on", 0.9f}});  // cup on plate (strong) and plate on cup (weaker): a cycle
  f.seen(3, 4, 4, {{"standing on", 4}});
  f.field(4, 3, {{"standing on", 0.6f}});
  f.seen(4, 3, 4, {{"standing on", 2}});   // (2 + 1.2) / 6 = 0.53
  f.field(4, 1, {{"standing on", 0.9f}});  // plate on table, table on... nothing: no cycle
  f.seen(4, 1, 4, {{"standing on", 4}});
  const EdgeRuleReport rep = keepEdges(f.g, f.ev, kPredicates, EdgeRuleOptions{});
  CHECK(f.kept(1, 2).empty());
  CHECK(f.kept(2, 1) == Names{"part of"});
  CHECK(f.kept(3, 4) == Names{"standing on"});
  CHECK(f.kept(4, 3).empty());
  CHECK(f.kept(4, 1) == Names{"standing on"});
  CHECK(rep.supportOnOwnPart == 1);
  CHECK(rep.supportCycles == 1);
  CHECK(rep.kept == 3);
}

TEST_CASE("edge rules: evidence of other instances is refused", "[graph]") {
  Fixture f({"cup", "table"});
  f.ev.instanceIds = {1, 3};
  CHECK_THROWS_AS(keepEdges(f.g, f.ev, kPredicates), std::invalid_argument);
}

TEST_CASE("fused labels: the views that name an instance outvote a field prior worth k views, an unnamed instance keeps the field's",
          "[graph]") {
  const std::vector<std::string> classes{"cup", "saucer", "table"};
  PredictedGraph g;
  TeacherEvidence ev;
  for (int id = 1; id <= 3; ++id) {
    GraphInstance inst;
    inst.id = id;
    inst.classProbs = {0.7f, 0.2f, 0.1f};  // the field says cup for all three
    inst.tags = {{"cup", 0.7f}, {"saucer", 0.2f}};
    g.instances.push_back(inst);
    ev.instanceIds.push_back(id);
  }
  ev.classVotes = {{3, 0, 0}, {0, 3, 0}, {0, 0, 0}};  // views named 1 a cup and 2 a saucer; 3 was never named
  CHECK(fuseLabels(g, ev, classes, 2.0f) == 1);
  CHECK(g.instances[0].label() == "cup");
  CHECK(g.instances[0].labelScore() == Approx((3 + 2 * 0.7) / 5.0));
  CHECK(g.instances[1].label() == "saucer");
  CHECK(g.instances[1].labelScore() == Approx((3 + 2 * 0.2) / 5.0));
  CHECK(g.instances[1].tags.size() == 2);
  CHECK(g.instances[1].tags[1].first == "cup");
  CHECK(g.instances[2].label() == "cup");  // no view: the field's
  CHECK(g.instances[2].classProbs[0] == Approx(0.7f));
  // One view against a prior worth 10: the field stands.
  ev.classVotes = {{0, 0, 0}, {0, 0, 0}, {0, 1, 0}};
  CHECK(fuseLabels(g, ev, classes, 10.0f) == 0);
  CHECK(g.instances[2].label() == "cup");
  // Evidence of other instances is refused.
  ev.instanceIds = {1, 2};
  CHECK_THROWS(fuseLabels(g, ev, classes, 2.0f));
}

TEST_CASE("edge rules: the graph with fused scores ranks each seen pair's predicates by field and views, unseen pairs by the field",
          "[graph]") {
  Fixture f({"cup", "table", "lamp"});
  f.field(1, 2, {{"standing on", 0.4f}, {"close by", 0.9f}});
  f.seen(1, 2, 4, {{"standing on", 3}});  // standing on (3 + 0.8) / 6 = 0.633 above close by 1.8 / 6 = 0.3
  f.field(1, 3, {{"close by", 0.95f}});   // never seen together: the field's order stands
  const PredictedGraph fused = withFusedScores(f.g, f.ev, kPredicates, 2.0f);
  REQUIRE(fused.pairs.size() == 2);
  CHECK(fused.pairs[0].predicates[0].first == "standing on");
  CHECK(fused.pairs[0].predicates[0].second == Approx(3.8f / 6.0f));
  CHECK(fused.pairs[0].predicates[1].first == "close by");
  CHECK(fused.pairs[0].predicates[1].second == Approx(0.3f));
  CHECK(fused.pairs[1].predicates == f.g.pairs[1].predicates);
  // The graph given keeps the field's own scores.
  CHECK(f.g.pairs[0].predicates[1] == std::pair<std::string, float>{"standing on", 0.4f});
  // Evidence of other instances is refused.
  Fixture other({"cup"});
  CHECK_THROWS_AS(withFusedScores(f.g, other.ev, kPredicates, 2.0f), std::invalid_argument);
}
