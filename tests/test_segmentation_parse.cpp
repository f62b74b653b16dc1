// Segmentation queries as people phrase them: the parser (roles, open sides, "the other", plurals, prepositions,
// refusals and their messages), the nouns' classes, and the answer on a hand-built graph with a table of the
// head's scores (object role, contact through parts, a thing not standing on its own part).
#include <catch2/catch.hpp>

#include <filesystem>
#include <map>
#include <set>
#include <tuple>

#include "fields/graph/segmentation.h"
#include "fields/scene/scene_relations.h"
#include "fields/supervision/class_match.h"
#include "fields/supervision/wordnet_encoder.h"

using namespace splatrel;
using Names = std::vector<std::string>;

namespace {
struct Parser {
  HashTextEncoder enc;
  Vocabulary predicates = embedVocabulary(enc, geometricPredicates());
  RelationQueryText operator()(const std::string& text) { return parseRelationQuery(text, enc, predicates); }
  // The refusal's message ("" when it parses).
  std::string refusal(const std::string& text) {
    try {
      parseRelationQuery(text, enc, predicates);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  }
};

bool haveWordNet() { return std::filesystem::exists(std::filesystem::path(WordNetTextEncoder::defaultDir()) / "data.noun"); }
}  // namespace

TEST_CASE("segment parse: subject role, relative clauses with 'that is', open subjects", "[segment]") {
  Parser parse;
  auto q = parse("the picture standing on the shelf");
  CHECK(q.answer == QueryRole::Subject);
  CHECK(q.subject == "picture");
  CHECK(q.object == "shelf");
  CHECK(q.predicates == Names{"standing on"});
  CHECK(q.answerNoun() == "picture");
  CHECK(q.partnerNoun() == "shelf");
  CHECK_FALSE(q.otherPartner);

  q = parse("the lid that is part of the teapot");
  CHECK(q.answer == QueryRole::Subject);
  CHECK(q.subject == "lid");
  CHECK(q.object == "teapot");
  CHECK(q.predicates == Names{"part of"});

  q = parse("show me the cups which are standing on the table");
  CHECK(q.answer == QueryRole::Subject);
  CHECK(q.subject == "cups");
  CHECK(q.object == "table");
  CHECK(q.predicates == Names{"standing on"});

  q = parse("what stands on the table");
  CHECK(q.answer == QueryRole::Subject);
  CHECK(q.subject.empty());
  CHECK(q.object == "table");
  CHECK(q.predicateText == "stands on");
  CHECK(q.predicates == Names{"standing on"});

  q = parse("what is on the table");
  CHECK(q.subject.empty());
  CHECK(q.object == "table");
  CHECK(q.predicates == Names{"standing on", "lying on", "hanging on"});

  q = parse("which cup is on the table");
  CHECK(q.answer == QueryRole::Subject);
  CHECK(q.subject == "cup");
  CHECK(q.object == "table");

  q = parse("everything lying on the shelf board");
  CHECK(q.subject.empty());
  CHECK(q.object == "shelf board");
  CHECK(q.predicates == Names{"lying on"});
}

TEST_CASE("segment parse: object role, the answer named before the subject or asked for", "[segment]") {
  Parser parse;
  auto q = parse("the saucer the cup is standing on");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "saucer");
  CHECK(q.subject == "cup");
  CHECK(q.predicates == Names{"standing on"});
  CHECK(q.answerNoun() == "saucer");
  CHECK(q.partnerNoun() == "cup");

  q = parse("the wall the window is attached to");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "wall");
  CHECK(q.subject == "window");
  CHECK(q.predicates == Names{"attached to"});

  q = parse("the shelf board that the books are lying on");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "shelf board");
  CHECK(q.subject == "books");
  CHECK(q.predicates == Names{"lying on"});

  q = parse("the table which the lamp stands on");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "table");
  CHECK(q.subject == "lamp");
  CHECK(q.predicates == Names{"standing on"});

  q = parse("what is the lamp standing on");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object.empty());
  CHECK(q.subject == "lamp");
  CHECK(q.predicates == Names{"standing on"});

  q = parse("What's the lamp standing on?");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.subject == "lamp");
  CHECK(q.object.empty());

  q = parse("what does the lamp stand on");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.subject == "lamp");
  CHECK(q.predicates == Names{"standing on"});

  q = parse("which table is the lamp standing on");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "table");
  CHECK(q.subject == "lamp");

  q = parse("the bowl the apple is in");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "bowl");
  CHECK(q.subject == "apple");
  CHECK(q.predicates == Names{"inside", "standing in"});
}

TEST_CASE("segment parse: 'the other', prepositions and multi-word relations in either role", "[segment]") {
  Parser parse;
  auto q = parse("the cup higher than the other cup");
  CHECK(q.subject == "cup");
  CHECK(q.object == "cup");
  CHECK(q.otherPartner);
  CHECK(q.predicates == Names{"higher than"});

  q = parse("the cabinet bigger than the other one");
  CHECK(q.subject == "cabinet");
  CHECK(q.object == "cabinet");
  CHECK(q.otherPartner);
  CHECK(q.predicates == Names{"bigger than"});

  q = parse("the cup the other cup is lower than");
  CHECK(q.answer == QueryRole::Object);
  CHECK(q.object == "cup");
  CHECK(q.subject == "cup");
  CHECK(q.otherPartner);

  const std::map<std::string, Names> prepositions = {{"on", {"standing on", "lying on", "hanging on"}},
                                                     {"in", {"inside", "standing in"}},
                                                     {"under", {"lower than"}},
                                                     {"below", {"lower than"}},
                                                     {"above", {"higher than"}},
                                                     {"next to", {"close by"}},
                                                     {"beside", {"close by"}},
                                                     {"near", {"close by"}},
                                                     {"on top of", {"standing on", "lying on"}}};
  for (const auto& [prep, preds] : prepositions) {
    INFO(prep);
    q = parse("the cup " + prep + " the table");
    CHECK(q.answer == QueryRole::Subject);
    CHECK(q.subject == "cup");
    CHECK(q.object == "table");
    CHECK(q.predicateText == prep);
    CHECK(q.predicates == preds);
    q = parse("the table the cup is " + prep);
    CHECK(q.answer == QueryRole::Object);
    CHECK(q.subject == "cup");
    CHECK(q.object == "table");
    CHECK(q.predicates == preds);
    q = parse("what is the cup " + prep);
    CHECK(q.answer == QueryRole::Object);
    CHECK(q.subject == "cup");
    CHECK(q.object.empty());
    CHECK(q.predicates == preds);
  }
  // A verb before a preposition goes with it, and where the two name one predicate of the alias, that one.
  q = parse("the chair standing next to the table");
  CHECK(q.predicateText == "standing next to");
  CHECK(q.predicates == Names{"close by"});
  CHECK(q.subject == "chair");
  q = parse("the mug that sits on the counter");
  CHECK(q.predicateText == "sits on");
  CHECK(q.subject == "mug");
  CHECK(q.object == "counter");
  // Nouns ending like verbs are nouns: "the painting above the sofa".
  q = parse("the painting above the sofa");
  CHECK(q.subject == "painting");
  CHECK(q.predicates == Names{"higher than"});
  q = parse("the ceiling light attached to the ceiling");
  CHECK(q.subject == "ceiling light");
  CHECK(q.object == "ceiling");
  CHECK(q.predicates == Names{"attached to"});
}

TEST_CASE("segment parse: what cannot be read is refused with a message naming the text and the problem", "[segment]") {
  Parser parse;
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"", "the query text is empty"},
      {"the red cup", "cannot find a relation in 'the red cup'"},
      {"the cup not on the table", "'the cup not on the table': negation ('not') is not understood"},
      {"the cup that isn't on the table", "negation ('isn't') is not understood"},
      {"the cup on the table next to the lamp", "several relations ('on', 'next to')"},
      {"the cup and the lamp on the table", "'and' joins several nouns or relations"},
      {"the cup behind the lamp", "directions ('behind') are not understood"},
      {"the cup standing on", "'the cup standing on' ends with the relation 'standing on' without naming both sides"},
      {"the saucer cup is standing on", "without naming both sides"},
      {"the cup on the", "no object after the relation 'on' in 'the cup on the'"},
      {"the saucer on which the cup stands", "'on which' clauses are not understood"},
      {"the cup the lamp the table is next to", "cannot tell the nouns apart in 'lamp the table'"},
      {"what is higher than the other", "'the other' needs a noun"},
      {"what is on something", "names no noun on either side of the relation 'on'"},
  };
  for (const auto& [text, message] : refused) {
    INFO(text);
    const std::string got = parse.refusal(text);
    CHECK_THAT(got, Catch::Contains(message));
  }
  // A refusal is no accident of the words: the same sentences without the problem parse.
  CHECK(parse.refusal("the cup on the table").empty());
  CHECK(parse.refusal("the cup next to the lamp").empty());
  CHECK(parse.refusal("the cup higher than the other").empty());
}

TEST_CASE("segment nouns: plurals to their singular class, nearest class when near enough, named in the answer", "[segment]") {
  HashTextEncoder enc;
  const Names classes = {"cup", "shelf", "shelf board", "glass", "box", "battery", "table leg"};
  auto m = matchQueryNoun("cup", enc, classes);
  CHECK(m.match.name == "cup");
  CHECK(m.singular.empty());
  CHECK(m.described == "cup");
  const std::map<std::string, std::string> plurals = {
      {"cups", "cup"},  {"shelves", "shelf"},     {"shelf boards", "shelf board"}, {"glasses", "glass"},
      {"boxes", "box"}, {"batteries", "battery"}, {"Table  Legs", "table leg"}};
  for (const auto& [noun, cls] : plurals) {
    INFO(noun);
    m = matchQueryNoun(noun, enc, classes);
    CHECK(m.match.name == cls);
    CHECK(m.match.exact);
    CHECK(m.singular == cls);
    CHECK(m.described == normalizedNoun(noun) + " -> " + cls);
  }
  m = matchQueryNoun("glass", enc, classes);  // a class ending in s is its own name
  CHECK(m.singular.empty());
  CHECK(m.described == "glass");
  try {
    matchQueryNoun("zebras", enc, classes);
    FAIL("a noun near no class is refused");
  } catch (const std::runtime_error& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains("no class like 'zebras'") && Catch::Contains("cup, shelf"));
  }
  if (!haveWordNet()) {
    WARN("nearest-class cases skipped: no WordNet at " << WordNetTextEncoder::defaultDir());
    return;
  }
  const Names room = {"cup", "plate", "table", "lamp"};
  m = matchQueryNoun("saucer", enc, room);
  CHECK(m.match.name == "plate");
  CHECK_FALSE(m.match.exact);
  CHECK_THAT(m.described, Catch::StartsWith("saucer -> plate 0."));
  m = matchQueryNoun("saucers", enc, room);
  CHECK(m.match.name == "plate");
  CHECK_THAT(m.described, Catch::StartsWith("saucers -> plate 0."));
}

namespace {
// The head's scores as a table (0.1 where not set) and which instances touch.
struct TableRelations : InstanceRelations {
  std::map<std::tuple<int, QueryRole, std::string, int>, float> score;
  std::set<std::pair<int, int>> touches;
  float relevancy(int query, QueryRole role, const std::string& predicate, int other) override {
    auto it = score.find({query, role, predicate, other});
    return it == score.end() ? 0.1f : it->second;
  }
  bool touching(int a, int b) override { return touches.count({std::min(a, b), std::max(a, b)}) > 0; }
  void touch(int a, int b) { touches.insert({std::min(a, b), std::max(a, b)}); }
};

GraphInstance instance(int id, const std::string& label, glm::vec3 lo, glm::vec3 hi) {
  GraphInstance g;
  g.id = id;
  g.tags = {{label, 0.9f}};
  g.boxMin = lo, g.boxMax = hi, g.centroid = 0.5f * (lo + hi);
  return g;
}

// A floor, a table top with a leg (its part: the top does not reach the floor), a cup on the table, a cup on a
// plate on the table, a lamp on the table. The head says what heads say: the second cup stands on the table too
// (it does not touch it), the table stands on its leg, the leg on the table.
struct Room {
  HashTextEncoder enc;
  Vocabulary classes = embedVocabulary(enc, {"floor", "table", "table leg", "cup", "plate", "lamp"});
  Vocabulary predicates = embedVocabulary(enc, geometricPredicates());
  PredictedGraph graph;
  TableRelations rel;
  Room() {
    graph.clusterRadius = 0.05f;
    graph.instances = {instance(1, "floor", {-2, 0, -2}, {2, 0, 2}),
                       instance(2, "table", {0, 0.7f, 0}, {1, 0.75f, 1}),
                       instance(3, "table leg", {0, 0, 0}, {0.05f, 0.68f, 0.05f}),
                       instance(4, "cup", {0.2f, 0.75f, 0.2f}, {0.3f, 0.85f, 0.3f}),
                       instance(5, "cup", {0.65f, 0.77f, 0.65f}, {0.75f, 0.87f, 0.75f}),
                       instance(6, "plate", {0.6f, 0.75f, 0.6f}, {0.8f, 0.77f, 0.8f}),
                       instance(7, "lamp", {0.4f, 0.75f, 0.4f}, {0.5f, 1.1f, 0.5f})};
    const auto S = QueryRole::Subject;
    rel.score[{4, S, "standing on", 2}] = 0.8f;
    rel.score[{5, S, "standing on", 6}] = 0.8f;
    rel.score[{5, S, "standing on", 2}] = 0.7f;
    rel.score[{6, S, "lying on", 2}] = 0.8f;
    rel.score[{7, S, "standing on", 2}] = 0.9f;
    rel.score[{2, S, "standing on", 1}] = 0.8f;
    rel.score[{2, S, "standing on", 3}] = 0.9f;
    rel.score[{3, S, "standing on", 2}] = 0.7f;
    rel.score[{4, S, "higher than", 5}] = 0.8f;
    rel.score[{5, S, "lower than", 4}] = 0.8f;
    rel.score[{2, QueryRole::Object, "part of", 3}] = 0.8f;
    for (auto [a, b] : {std::pair{4, 2}, {6, 2}, {5, 6}, {7, 2}, {3, 2}, {3, 1}}) rel.touch(a, b);
  }
  SegmentResult ask(const std::string& text, bool contact = true, float floor = 1.0f) {
    return answerRelationQuery(graph, rel, enc, classes, predicates, text, AnswerRule{0.5f, floor, contact});
  }
  std::vector<int> answer(const std::string& text, bool contact = true) {
    std::vector<int> k = ask(text, contact).kept;
    std::sort(k.begin(), k.end());
    return k;
  }
};
}  // namespace

TEST_CASE("segment answer: subject and object roles on a hand-built graph, contact through parts, not on its own part", "[segment]") {
  Room room;
  using Ids = std::vector<int>;
  CHECK(room.answer("the cup standing on the table") == Ids{4});
  CHECK(room.answer("the cup standing on the table", false) == Ids{4, 5});  // without contact the head's 0.7 passes
  CHECK(room.answer("the cups on the table") == Ids{4});
  CHECK(room.answer("the plate the cup is standing on") == Ids{6});
  CHECK(room.answer("the table the cup is standing on") == Ids{2});
  CHECK(room.answer("the table the cup is standing on", false) == Ids{2});
  CHECK(room.answer("the plate the cup is standing on", false) == Ids{6});
  CHECK(room.answer("what is the lamp standing on") == Ids{2});
  // The top does not touch the floor; its leg does. The leg is the table's part: the table does not stand on it.
  CHECK(room.answer("what is the table standing on") == Ids{1});
  CHECK(room.answer("the floor the table is standing on") == Ids{1});
  CHECK(room.answer("the table standing on the floor") == Ids{2});
  // The leg stands on the table by the head, and touches it; it is the table's part, so not an answer.
  CHECK(room.answer("what stands on the table") == Ids{4, 7});
  CHECK(room.answer("what is on the table") == Ids{4, 6, 7});
  CHECK(room.answer("the cup higher than the other cup") == Ids{4});
  CHECK(room.answer("the cup the other cup is lower than") == Ids{4});
  CHECK(room.answer("the cup lower than the other cup") == Ids{5});

  const SegmentResult r = room.ask("the plate the cup is standing on");
  CHECK_FALSE(r.belowThreshold);
  CHECK(r.query.answer == QueryRole::Object);
  CHECK(r.subjectClass == "cup");
  CHECK(r.objectClass == "plate");
  CHECK(r.objectInstances == std::vector<int>{6});
  CHECK(r.partnerInstances == (std::vector<int>{4, 5}));
  REQUIRE(r.candidates.size() == 1);
  CHECK(r.candidates[0].instance == 6);
  CHECK(r.candidates[0].bestObject == 5);  // the partner: the cup standing on it
  CHECK(r.candidates[0].score == Approx(0.8f));
  const SegmentResult plural = room.ask("the cups on the table");
  CHECK(plural.subjectMatch == "cups -> cup");
  CHECK(plural.objectMatch == "table");
  const SegmentResult open = room.ask("what is the lamp standing on");
  CHECK(open.objectClass.empty());
  CHECK(open.objectInstances.size() == 6);  // every instance but the lamp
  CHECK(open.partnerInstances == std::vector<int>{7});
}

TEST_CASE("segment answer: the best candidate below the threshold answers above the floor, nothing below it", "[segment]") {
  Room room;
  const auto S = QueryRole::Subject;
  // The lamp on the table, scored 0.4 with the plate (they touch): not past 0.5, but the best the query can mean.
  room.rel.score[{7, S, "close by", 6}] = 0.4f;
  room.rel.score[{4, S, "close by", 6}] = 0.3f;
  room.rel.touch(7, 6);
  const SegmentResult off = room.ask("the lamp next to the plate", true, 1.0f);
  CHECK(off.kept.empty());
  const SegmentResult on = room.ask("the lamp next to the plate", true, 0.25f);
  CHECK(on.kept == std::vector<int>{7});
  CHECK(on.belowThreshold);
  REQUIRE(on.candidates.size() == 1);
  CHECK(on.candidates[0].kept);
  // Only the best: of the two things close by the plate, the lamp (0.4), not the cup (0.3).
  CHECK(room.ask("what is next to the plate", true, 0.25f).kept == std::vector<int>{7});
  // Below the floor the answer stays empty: the cup is not on the lamp by any evidence.
  const SegmentResult none = room.ask("the cup standing on the lamp", true, 0.25f);
  CHECK(none.kept.empty());
  CHECK_FALSE(none.belowThreshold);
  // A thing rests on one support: the lamp scores 0.4 "standing on" the plate it touches, but stands on the table at
  // 0.9, so the floor gives no answer; the plate's 0.4 alone (the table's score lowered) would.
  room.rel.score[{7, S, "standing on", 6}] = 0.4f;
  CHECK(room.ask("the lamp standing on the plate", true, 0.25f).kept.empty());
  room.rel.score[{7, S, "standing on", 2}] = 0.3f;
  CHECK(room.ask("the lamp standing on the plate", true, 0.25f).kept == std::vector<int>{7});
  room.rel.score[{7, S, "standing on", 2}] = 0.9f;
  // Where a candidate passes the threshold, the floor adds nothing.
  CHECK(room.ask("the cups on the table", true, 0.25f).kept == std::vector<int>{4});
  CHECK_FALSE(room.ask("the cups on the table", true, 0.25f).belowThreshold);
}

TEST_CASE(
    "segment answer: a part is no larger than its whole and belongs to its best whole, one support per subject, a part touches its whole's "
    "parts",
    "[segment]") {
  // A low table on a rug (by its leg), a tall lamp on the table near the leg, a picture leaning on the lamp on the
  // table. The head: the rug "part of" the table 0.9; the leg part of the table 0.8 and of the lamp 0.6; the lamp
  // standing on the rug 0.85 (more than on the table, 0.7); the picture standing on the table 0.7 and on the lamp
  // 0.6. A shelf with a side and a board held by the side alone.
  HashTextEncoder enc;
  const Vocabulary classes =
      embedVocabulary(enc, {"floor", "rug", "table", "table leg", "lamp", "picture", "shelf", "shelf side", "shelf board"});
  const Vocabulary predicates = embedVocabulary(enc, geometricPredicates());
  PredictedGraph graph;
  graph.clusterRadius = 0.05f;
  graph.instances = {instance(1, "floor", {-3, 0, -3}, {3, 0, 3}),
                     instance(2, "rug", {-1, 0.01f, -1}, {2, 0.02f, 2}),
                     instance(3, "table", {0, 0.45f, 0}, {1, 0.5f, 1}),
                     instance(4, "table leg", {0, 0.02f, 0}, {0.05f, 0.43f, 0.05f}),
                     instance(5, "lamp", {0.4f, 0.5f, 0.4f}, {0.6f, 1.25f, 0.6f}),
                     instance(6, "picture", {0.62f, 0.5f, 0.4f}, {0.7f, 0.7f, 0.45f}),
                     instance(7, "shelf", {2, 0.02f, 0}, {2.6f, 1.2f, 0.3f}),
                     instance(8, "shelf side", {2, 0.02f, 0}, {2.02f, 1.2f, 0.3f}),
                     instance(9, "shelf board", {2.02f, 0.5f, 0}, {2.58f, 0.52f, 0.3f})};
  TableRelations rel;
  const auto S = QueryRole::Subject, O = QueryRole::Object;
  rel.score[{3, S, "standing on", 2}] = 0.8f;
  rel.score[{5, S, "standing on", 2}] = 0.85f;
  rel.score[{5, S, "standing on", 3}] = 0.7f;
  rel.score[{6, S, "standing on", 3}] = 0.7f;
  rel.score[{6, S, "standing on", 5}] = 0.6f;
  rel.score[{3, O, "part of", 2}] = 0.9f;
  rel.score[{3, O, "part of", 4}] = 0.8f;
  rel.score[{5, O, "part of", 4}] = 0.6f;
  rel.score[{7, O, "part of", 8}] = 0.8f;  // the side is the shelf's part
  rel.score[{9, S, "part of", 7}] = 0.7f;  // the board is too, and touches only the side
  for (auto [a, b] : {std::pair{1, 2}, {2, 4}, {4, 3}, {5, 3}, {6, 3}, {6, 5}, {8, 7}, {9, 8}}) rel.touch(a, b);
  auto answer = [&](const std::string& text) {
    std::vector<int> k = answerRelationQuery(graph, rel, enc, classes, predicates, text, AnswerRule{0.5f, 1.0f, true}).kept;
    std::sort(k.begin(), k.end());
    return k;
  };
  using Ids = std::vector<int>;
  CHECK(answer("what is the table standing on") == Ids{2});    // the rug is larger than the table: no part of it
  CHECK(answer("what is the lamp standing on") == Ids{3});     // the leg is the table's part, not the lamp's
  CHECK(answer("what is the picture standing on") == Ids{3});  // its best support only
  CHECK(answer("the table the picture is standing on") == Ids{3});
  CHECK(answer("the lamp the picture is standing on") == Ids{5});        // its best among the lamps: they are the candidates
  CHECK(answer("the picture standing on the lamp") == Ids{6});           // asked of the lamp, the head's 0.6 stands
  CHECK(answer("the shelf board that is part of the shelf") == Ids{9});  // through the shelf's side
}
