// The wordnet text encoder (reading WordNet, phrases, determinism, relation phrases as hash keeps them), the
// nearest-class helper, and the paraphrase benchmark (tests/fixtures/paraphrase_benchmark.tsv) with both encoders.
#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "fields/graph/graph_eval.h"
#include "fields/graph/segmentation.h"
#include "fields/scene/scene_relations.h"
#include "fields/supervision/class_match.h"
#include "fields/supervision/wordnet_encoder.h"
#include "tests/paraphrase_benchmark.h"
#include "tests/temp_dir.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
bool haveWordNet() { return fs::exists(fs::path(WordNetTextEncoder::defaultDir()) / "data.noun"); }
#define REQUIRE_WORDNET()                                                                                             \
  if (!haveWordNet()) {                                                                                               \
    WARN("skipped: no WordNet at " << WordNetTextEncoder::defaultDir() << " (Debian: apt-get install wordnet-base)"); \
    return;                                                                                                           \
  }
float sim(TextEncoder& e, const std::string& a, const std::string& b) { return e.similarity(a, b); }
float cosOf(TextEncoder& e, const std::string& a, const std::string& b) {
  auto v = e.encode({a, b});
  return cosineSimilarity(v[0], v[1]);
}
}  // namespace

TEST_CASE("wordnet encoder: reads WordNet, unit vectors, deterministic, names the missing file", "[encoder][wordnet]") {
  CHECK_THROWS_WITH(makeTextEncoder("wordnet:/nonexistent/dict"),
                    Catch::Contains("/nonexistent/dict/index.noun") && Catch::Contains("wordnet-base"));
  REQUIRE_WORDNET();
  auto e = makeTextEncoder("wordnet");
  CHECK(e->id() == "wordnet-v1-2560-wn3.0");
  CHECK(e->dim() == 2560);
  auto v = e->encode({"the sugar bowl", "sofa", "   "});
  REQUIRE(v.size() == 3);
  for (int k = 0; k < 2; ++k) {
    double n = 0;
    for (float x : v[size_t(k)]) n += double(x) * x;
    CHECK(n == Approx(1.0).margin(1e-5));
  }
  for (float x : v[2]) CHECK(x == 0.0f);
  WordNetTextEncoder again;  // a second encoder (the database shared): the same vectors, bit for bit
  CHECK(again.encode({"the sugar bowl"})[0] == v[0]);
  // A folder without WordNet's files is refused naming the file.
  fs::path d = test::freshTempDir("wordnet_partial");
  fs::copy_file(fs::path(WordNetTextEncoder::defaultDir()) / "index.noun", d / "index.noun");
  CHECK_THROWS_WITH(WordNetTextEncoder(d.string()), Catch::Contains((d / "data.noun").string()));
  fs::remove_all(d);
}

TEST_CASE("wordnet encoder: phrases read as nouns with the head last, collocations and closed compounds", "[encoder][wordnet]") {
  REQUIRE_WORDNET();
  WordNetTextEncoder e;
  CHECK(e.nouns("the sugar bowl") == std::vector<std::string>{"sugar_bowl"});
  CHECK(e.nouns("Coffee  Table") == std::vector<std::string>{"coffee_table"});
  CHECK(e.nouns("door frame") == std::vector<std::string>{"doorframe"});
  CHECK(e.nouns("chest of drawers") == std::vector<std::string>{"chest_of_drawers"});
  CHECK(e.nouns("the leg of the table") == std::vector<std::string>{"table", "leg"});
  CHECK(e.nouns("ceiling light") == std::vector<std::string>{"ceiling", "light"});
  // Relation phrases have no nouns: their vectors are the hash encoder's.
  CHECK(e.nouns("standing on").empty());
  CHECK(e.nouns("left").empty());
  CHECK(e.nouns("bigger than").empty());
}

TEST_CASE("wordnet encoder: synonyms and close hyponyms near, distinct objects apart", "[encoder][wordnet]") {
  REQUIRE_WORDNET();
  WordNetTextEncoder e;
  HashTextEncoder h;
  // The same synset, a hyponym, a collocation: near; the hash encoder sees no shared letters in most of them.
  CHECK(sim(e, "couch", "sofa") > 0.8f);
  CHECK(sim(e, "teacup", "cup") > 0.7f);
  CHECK(sim(e, "coffee table", "table") > 0.8f);
  CHECK(sim(e, "saucer", "plate") > 0.55f);
  CHECK(sim(h, "saucer", "plate") < 0.1f);
  CHECK(sim(h, "couch", "sofa") < 0.2f);
  // ... and ranked before the neighbours.
  for (const auto& [noun, want] : std::vector<std::pair<std::string, std::string>>{
           {"teacup", "cup"}, {"soup bowl", "bowl"}, {"dinner plate", "plate"}, {"saucer", "plate"}, {"mixing bowl", "bowl"}}) {
    INFO(noun);
    CHECK(nearestClass(e, noun, {"cup", "bowl", "plate"}).name == want);
  }
  CHECK(sim(e, "couch", "sofa") > sim(e, "couch", "chair") + 0.3f);
  // The vectors agree: a synonym's cosine above a sibling's.
  CHECK(cosOf(e, "couch", "sofa") > cosOf(e, "couch", "chair"));
  CHECK(cosOf(e, "teacup", "cup") > cosOf(e, "teacup", "bowl"));
  // Distractors stay below the threshold.
  const float th = nearEnoughThreshold(e.id());
  for (const char* far : {"zebra", "volcano", "democracy", "the weather"}) {
    INFO(far);
    CHECK(nearestClass(e, far, {"cup", "table", "sofa", "lamp", "rug"}).similarity < th);
  }
}

TEST_CASE("wordnet encoder: relation phrases placed exactly as the hash encoder places them", "[encoder][wordnet]") {
  REQUIRE_WORDNET();
  WordNetTextEncoder e;
  HashTextEncoder h;
  // The 3DSSG predicates and the scenes' (docs/text_encoders.md): every pair's cosine and similarity is hash's.
  const std::vector<std::string> preds = {
      "none",         "supported by", "left",         "right",       "front",        "behind",           "close by",
      "inside",       "bigger than",  "smaller than", "higher than", "lower than",   "same symmetry as", "same as",
      "attached to",  "standing on",  "lying on",     "hanging on",  "connected to", "leaning against",  "part of",
      "belonging to", "build in",     "standing in",  "cover",       "lying in",     "hanging in",       "on top of"};
  const auto ve = e.encode(preds), vh = h.encode(preds);
  float worst = 0;
  for (size_t i = 0; i < preds.size(); ++i)
    for (size_t j = i + 1; j < preds.size(); ++j) {
      worst = std::max(worst, std::abs(cosineSimilarity(ve[i], ve[j]) - cosineSimilarity(vh[i], vh[j])));
      worst = std::max(worst, std::abs(e.similarity(preds[i], preds[j]) - cosineSimilarity(vh[i], vh[j])));
    }
  CHECK(worst < 1e-5f);
}

TEST_CASE("class match: the nearest class when near enough, named with its similarity", "[encoder]") {
  HashTextEncoder h;
  const std::vector<std::string> classes = {"table", "coffee table", "Sugar Bowl", "lamp"};
  auto m = matchClass(h, "  sugar   bowl ", classes);
  REQUIRE(m);
  CHECK(m->exact);
  CHECK(m->name == "Sugar Bowl");
  CHECK(describeMatch("sugar bowl", *m) == "Sugar Bowl");
  m = matchClass(h, "coffee tables", classes);
  REQUIRE(m);
  CHECK(m->name == "coffee table");
  CHECK_FALSE(m->exact);
  char want[64];
  std::snprintf(want, sizeof want, "coffee tables -> coffee table %.2f", m->similarity);
  CHECK(describeMatch("Coffee  tables", *m) == want);
  CHECK_FALSE(matchClass(h, "zebra", classes));
  CHECK_FALSE(matchClass(h, "lamp", {}));
  CHECK(nearestClass(h, "zebra", classes).index >= 0);  // nearest, however far
  CHECK(nearEnoughThreshold(h.id()) == 0.5f);
  // classMatchingEncoder is the wordnet encoder where WordNet is installed, else the one given.
  TextEncoder& c = classMatchingEncoder(h);
  CHECK((haveWordNet() ? c.id().rfind("wordnet-", 0) == 0 : &c == &h));
  if (haveWordNet()) {
    m = matchClass(c, "saucer", {"cup", "plate", "table"});
    REQUIRE(m);
    CHECK(m->name == "plate");
    CHECK(describeMatch("saucer", *m).rfind("saucer -> plate 0.", 0) == 0);
  }
}

TEST_CASE("paraphrase benchmark: top-1 class and false matches, wordnet beside hash", "[encoder][wordnet]") {
  const auto items = test::loadParaphraseBenchmark(test::sourcePath("tests/fixtures/paraphrase_benchmark.tsv"));
  int positives = 0, distractors = 0;
  for (const auto& it : items) (it.accepted.empty() ? distractors : positives)++;
  CHECK(positives >= 150);
  CHECK(distractors >= 50);
  if (!fs::exists(test::ssgClassesPath()))
    WARN("3DSSG items left out: no " << test::ssgClassesPath() << " (set SPLATREL_3DSSG_VOCAB to its folder)");
  HashTextEncoder h;
  const auto rh = test::runParaphraseBenchmark(h, items);
  std::printf("paraphrase benchmark, hash (threshold %.2f): top-1 %.3f (%d/%d), false matches %.3f (%d/%d)\n", nearEnoughThreshold(h.id()),
              rh.top1(), rh.correct, rh.positives, rh.falseMatchRate(), rh.falseMatches, rh.distractors);
  CHECK(rh.falseMatchRate() <= 0.10f);
  REQUIRE_WORDNET();
  WordNetTextEncoder e;
  const auto r = test::runParaphraseBenchmark(e, items);
  std::printf("paraphrase benchmark, wordnet (threshold %.2f): top-1 %.3f (%d/%d), false matches %.3f (%d/%d)\n",
              nearEnoughThreshold(e.id()), r.top1(), r.correct, r.positives, r.falseMatchRate(), r.falseMatches, r.distractors);
  for (const auto& m : r.misses) UNSCOPED_INFO(m);
  // Measured 0.779 and 0.097 with the 3DSSG list (docs/text_encoders.md); the goal, 0.85, is not reached.
  CHECK(r.top1() >= 0.75f);
  CHECK(r.falseMatchRate() <= 0.10f);
  CHECK(r.top1() >= rh.top1() + 0.4f);
}

TEST_CASE("paraphrased segmentation queries: the nouns taken to the classes the plain queries name", "[encoder][wordnet]") {
  REQUIRE_WORDNET();
  // assets/queries/living_room_paraphrases.json says assets/queries/living_room.json in everyday words, line by line.
  const auto plain = loadSegmentationQueries(test::sourcePath("assets/queries/living_room.json"));
  const auto para = loadSegmentationQueries(test::sourcePath("assets/queries/living_room_paraphrases.json"));
  REQUIRE(plain.size() == para.size());
  HashTextEncoder h;
  const Vocabulary predicates = embedVocabulary(h, geometricPredicates());
  const std::vector<std::string> classes = test::benchmarkVocabulary("living_room");
  TextEncoder& wn = classMatchingEncoder(h);
  int same = 0, sameHash = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    INFO(para[i].text);
    CHECK(para[i].answers == plain[i].answers);
    const RelationQueryText a = parseRelationQuery(plain[i].text, h, predicates), b = parseRelationQuery(para[i].text, h, predicates);
    CHECK(a.predicates == b.predicates);
    auto taken = [&](TextEncoder& e, const std::string& noun) {
      if (noun.empty()) return std::string("(any)");
      auto m = matchClass(e, noun, classes);
      return m ? m->name : std::string("-");
    };
    same += taken(wn, b.subject) == taken(wn, a.subject) && taken(wn, b.object) == taken(wn, a.object);
    sameHash += taken(h, b.subject) == taken(h, a.subject) && taken(h, b.object) == taken(h, a.object);
  }
  std::printf("paraphrased living-room queries with their plain query's classes: wordnet %d of %zu, hash %d\n", same, plain.size(),
              sameHash);
  CHECK(same >= 10);  // measured 10: mug and bookcase are not taken (docs/text_encoders.md)
  CHECK(sameHash <= 2);
}
