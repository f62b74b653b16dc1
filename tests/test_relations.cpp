// Ground-truth relationships from geometry: a hand-built scene with an exact expected list, and the reviewed
// ground truth of every authored scene (tests/fixtures) against a fresh derivation from assets/scenes.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <map>
#include <sstream>
#include <fstream>
#include <filesystem>
#include <set>
#include <unistd.h>

#include "fields/graph/graph_eval.h"
#include "fields/graph/segmentation.h"
#include "fields/scene/scene_relations.h"
#include "fields/supervision/class_match.h"
#include "fields/supervision/text_encoder.h"
#include "tools/scene_authoring.h"

using namespace splatrel;

namespace {
SceneObject obj(int id, const std::string& name, const std::string& cls, glm::vec3 lo, glm::vec3 hi, int mesh, int parent = 0) {
  SceneObject o;
  o.id = id;
  o.name = name;
  o.className = cls;
  o.bboxMin = lo;
  o.bboxMax = hi;
  o.mesh = mesh;
  o.parent = parent;
  return o;
}

std::set<std::string> named(const SceneMesh& s, const std::vector<Relation>& rel) {
  std::set<std::string> out;
  for (const auto& r : rel) out.insert(s.objects[r.subject - 1].name + " | " + r.predicate + " | " + s.objects[r.object - 1].name);
  return out;
}
}  // namespace

TEST_CASE("relationships of a hand-built scene are exactly the expected ones", "[relations]") {
  SceneMesh s;
  s.objects = {obj(1, "floor", "floor", {-2, -0.02f, -2}, {2, 0, 2}, 1),
               obj(2, "wall", "wall", {-2, 0, -2.06f}, {2, 2.5f, -2}, 2),
               obj(3, "table", "table", {-0.5f, 0.7f, -0.5f}, {0.5f, 0.75f, 0.5f}, 10),
               obj(4, "leg", "table leg", {-0.05f, 0, -0.05f}, {0.05f, 0.7f, 0.05f}, 11, 3),
               obj(5, "boxA", "box", {0, 0.75f, 0}, {0.1f, 0.85f, 0.1f}, 12),
               obj(6, "boxB", "box", {1.0f, 0, 1.0f}, {1.1f, 0.1f, 1.1f}, 12),
               obj(7, "picture", "picture", {0, 1.2f, -2}, {0.4f, 1.5f, -1.97f}, 13),
               obj(8, "switch", "light switch", {1, 1, -2}, {1.05f, 1.08f, -1.98f}, 14),
               obj(9, "lamp", "lamp", {0.3f, 0.75f, 0.3f}, {0.4f, 1.0f, 0.4f}, 15)};
  s.objects[7].extras = {{"class", "light switch"}, {"relationships", {{{"predicate", "turns on"}, {"object", "lamp"}}}}};
  const std::set<std::string> expected = {"table | standing on | floor", "leg | part of | table",       "boxA | standing on | table",
                                          "boxA | smaller than | table", "table | bigger than | boxA",  "boxB | standing on | floor",
                                          "boxA | higher than | boxB",   "boxB | lower than | boxA",    "boxA | same as | boxB",
                                          "boxB | same as | boxA",       "picture | hanging on | wall", "switch | attached to | wall",
                                          "switch | turns on | lamp",    "lamp | standing on | table",  "lamp | smaller than | table",
                                          "table | bigger than | lamp",  "wall | attached to | floor"};
  std::set<std::string> got = named(s, deriveRelations(s));
  for (const auto& e : expected) CHECK(got.count(e) == 1);
  for (const auto& g : got) {
    INFO(g);
    CHECK(expected.count(g) == 1);
  }
  // Lifting boxA off the table removes its support and its comparatives.
  s.objects[4].bboxMin.y += 0.05f;
  s.objects[4].bboxMax.y += 0.05f;
  got = named(s, deriveRelations(s));
  CHECK(got.count("boxA | standing on | table") == 0);
  // Close by is relative to size: 28 cm is far for a 10 cm box and a 25 cm lamp, near for two 1 m boxes.
  CHECK(got.count("boxA | close by | lamp") == 0);
  s.objects.push_back(obj(10, "crate1", "crate", {2.2f, 0, -1.0f}, {3.2f, 1.0f, 0}, 16));
  s.objects.push_back(obj(11, "crate2", "crate", {2.2f, 0, 0.4f}, {3.2f, 1.0f, 1.4f}, 16));
  s.objects.push_back(obj(12, "crate3", "crate", {2.2f, 0, 2.68f}, {3.2f, 1.0f, 3.68f}, 16));
  got = named(s, deriveRelations(s));
  CHECK(got.count("crate1 | close by | crate2") == 1);  // 40 cm apart
  CHECK(got.count("crate2 | close by | crate3") == 0);  // 128 cm
}

TEST_CASE("same as: identical geometry in separate meshes (moved and turned) counts, a scaled copy does not", "[relations]") {
  // Three cups on a floor, each its own mesh (as exporters write them): cup2 is cup1 moved and turned 90 degrees
  // about y, cup3 is cup1 scaled by 1.2. An 8-vertex box stands for a cup's geometry.
  SceneMesh s;
  auto add = [&](int id, const std::string& name, const std::string& cls, glm::vec3 size, glm::vec3 at, bool turn) {
    const uint32_t base = uint32_t(s.positions.size());
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (int k = 0; k < 8; ++k) {
      glm::vec3 p((k & 1 ? 0.5f : -0.5f) * size.x, (k & 2 ? 1.0f : 0.0f) * size.y, (k & 4 ? 0.5f : -0.5f) * size.z);
      if (turn) p = glm::vec3(-p.z, p.y, p.x);
      p += at;
      s.positions.push_back(p);
      lo = glm::min(lo, p), hi = glm::max(hi, p);
    }
    const int f[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
    for (auto& q : f) {
      s.triangles.push_back({base + q[0], base + q[1], base + q[2]});
      s.triangles.push_back({base + q[0], base + q[2], base + q[3]});
      s.triangleObject.push_back(uint32_t(id)), s.triangleObject.push_back(uint32_t(id));
    }
    s.objects.push_back(obj(id, name, cls, lo, hi, 100 + id));
  };
  add(1, "floor", "floor", {4, 0.02f, 4}, {0, -0.02f, 0}, false);
  add(2, "cup1", "cup", {0.08f, 0.1f, 0.06f}, {0, 0, 0}, false);
  add(3, "cup2", "cup", {0.08f, 0.1f, 0.06f}, {1, 0, 0.5f}, true);
  add(4, "cup3", "cup", {0.096f, 0.12f, 0.072f}, {-1, 0, 0}, false);
  add(5, "box", "box", {0.08f, 0.1f, 0.06f}, {0, 0, 1}, false);  // the same geometry, another class
  const std::set<std::string> got = named(s, deriveRelations(s));
  CHECK(got.count("cup1 | same as | cup2") == 1);
  CHECK(got.count("cup2 | same as | cup1") == 1);
  CHECK(got.count("cup1 | same as | cup3") == 0);
  CHECK(got.count("cup3 | same as | cup2") == 0);
  CHECK(got.count("cup1 | same as | box") == 0);
}

TEST_CASE("support: an object sunk 2 cm into the floor still stands on it, one sunk deep into a box stands in it", "[relations]") {
  SceneMesh s;
  s.objects = {obj(1, "floor", "floor", {-2, -0.02f, -2}, {2, 0, 2}, 1),
               obj(2, "chair", "chair", {0, -0.02f, 0}, {0.5f, 0.9f, 0.5f}, 2),  // 2 cm below the floor's top
               obj(3, "bowl", "bowl", {1, 0, 1}, {1.3f, 0.1f, 1.3f}, 3),
               obj(4, "apple", "apple", {1.1f, 0.02f, 1.1f}, {1.18f, 0.1f, 1.18f}, 4),  // its bottom 8 cm into the bowl
               obj(5, "bowl2", "bowl", {-1.3f, 0, 1}, {-1, 0.1f, 1.3f}, 3),
               obj(6, "apple2", "apple", {-1.2f, 0.085f, 1.1f}, {-1.12f, 0.165f, 1.18f}, 5)};  // on a pile: 1.5 cm below the rim, above it
  const std::set<std::string> got = named(s, deriveRelations(s));
  CHECK(got.count("chair | standing on | floor") == 1);
  CHECK(got.count("apple | standing in | bowl") == 1);
  CHECK(got.count("apple | standing on | bowl") == 0);
  CHECK(got.count("apple2 | standing in | bowl2") == 1);  // sunk-in support is for floors and overhanging boxes only
  CHECK(got.count("apple2 | standing on | bowl2") == 0);
  RelationRules strict;
  strict.sinkShare = 0.0f;  // the old rule: within 1 cm only
  CHECK(named(s, deriveRelations(s, strict)).count("chair | standing on | floor") == 0);
}

TEST_CASE("authored scenes: derived relationships against the reviewed fixtures, precision and recall overall and per predicate",
          "[relations]") {
  const std::string dir = std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes";
  // The studio is furnished with third-party models (../shared/data/gltf): written here, left out when absent.
  const std::string models = std::string(SPLATREL_SOURCE_DIR) + "/../shared/data/gltf";
  const std::string studioDir = std::filesystem::temp_directory_path() / ("splatrel_studio_" + std::to_string(::getpid()));
  std::vector<std::string> scenes = {"living_room", "kitchen", "office", "lounge"};
  if (std::filesystem::exists(models + "/SheenChair")) scenes.push_back("studio");
  else WARN("studio left out: no Khronos sample models at " << models);
  size_t predicates = 0;
  std::set<std::string> allPredicates;
  for (const std::string& name : scenes) {
    SceneMesh s = loadGltfScene(name == "studio" ? writeStudio(studioDir, models) : dir + "/" + name + ".gltf");
    INFO(name);
    CHECK(s.objects.size() >= 8);
    std::set<std::string> got = named(s, deriveRelations(s));
    std::ifstream f(std::string(SPLATREL_SOURCE_DIR) + "/tests/fixtures/" + name + ".relationships.json");
    REQUIRE(f);
    nlohmann::json j = nlohmann::json::parse(f);
    std::set<std::string> want;
    for (const auto& r : j["relationships"]) {
      want.insert(r[0].get<std::string>() + " | " + r[1].get<std::string>() + " | " + r[2].get<std::string>());
      allPredicates.insert(r[1].get<std::string>());
    }
    // Per predicate: reviewed (want), derived (got), both.
    std::map<std::string, std::array<int, 3>> count, family;
    auto predicateOf = [](const std::string& t) {
      size_t a = t.find(" | "), b = t.rfind(" | ");
      return t.substr(a + 3, b - a - 3);
    };
    // The predicate families of issue #33's acceptance.
    auto familyOf = [](const std::string& p) -> std::string {
      if (p == "standing on" || p == "lying on" || p == "standing in") return "support";
      if (p == "attached to" || p == "hanging on") return "attachment";
      if (p == "bigger than" || p == "smaller than" || p == "higher than" || p == "lower than") return "comparatives";
      return p;
    };
    std::ostringstream missed, extra;
    for (const auto& w : want) {
      count[predicateOf(w)][0]++;
      family[familyOf(predicateOf(w))][0]++;
      if (got.count(w)) count[predicateOf(w)][2]++, family[familyOf(predicateOf(w))][2]++;
      else missed << "\n  " << w;
    }
    for (const auto& g : got) {
      count[predicateOf(g)][1]++;
      family[familyOf(predicateOf(g))][1]++;
      if (!want.count(g)) extra << "\n  " << g;
    }
    int both = 0;
    std::ostringstream table;
    for (const auto& [p, c] : count) {
      both += c[2];
      table << "\n  " << p << ": reviewed " << c[0] << ", derived " << c[1] << ", precision " << (c[1] ? double(c[2]) / c[1] : 1.0)
            << ", recall " << (c[0] ? double(c[2]) / c[0] : 1.0);
    }
    const double precision = got.empty() ? 0.0 : double(both) / got.size(), recall = double(both) / want.size();
    WARN(name << ": " << want.size() << " reviewed, " << got.size() << " derived, precision " << precision << ", recall " << recall
              << table.str() << "\nmissed:" << missed.str() << "\nnot reviewed:" << extra.str());
    CHECK(precision >= 0.90);
    CHECK(recall >= 0.90);
    for (const auto& [p, c] : count) {
      INFO(p);
      if (c[0] >= 5) CHECK(double(c[2]) / c[0] >= 0.80);
      if (c[1] >= 5) CHECK(double(c[2]) / c[1] >= 0.80);
    }
    for (const auto& [f, c] : family) {
      INFO("family " << f);
      if (c[0] >= 5) CHECK(double(c[2]) / c[0] >= 0.85);
      if (c[1] >= 5) CHECK(double(c[2]) / c[1] >= 0.85);
    }
    if (name == "studio") CHECK(s.objects.size() >= 25);
    predicates += want.size();
  }
  std::filesystem::remove_all(studioDir);
  CHECK(allPredicates.size() >= 10);
  CHECK(predicates > 100);
}

TEST_CASE("make-scenes reproduces the checked-in assets byte for byte", "[relations]") {
  const std::string tmp = std::filesystem::temp_directory_path() / ("splatrel_scenes_" + std::to_string(::getpid()));
  for (const auto& p : writeAuthoredScenes(tmp)) {
    std::string name = std::filesystem::path(p).filename().string();
    std::ifstream a(p), b(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/" + name);
    std::string sa((std::istreambuf_iterator<char>(a)), {}), sb((std::istreambuf_iterator<char>(b)), {});
    INFO(name << " differs: run `splatrel make-scenes assets/scenes` after changing tools/scene_authoring.cpp");
    CHECK(sa == sb);
  }
  std::filesystem::remove_all(tmp);
}

TEST_CASE("query files: each answer set is what the derived ground truth says of the query's subject, relation and object", "[relations]") {
  HashTextEncoder enc;
  const Vocabulary predicates = embedVocabulary(enc, geometricPredicates());
  const bool wordnet = classMatchingEncoder(enc).id().rfind("wordnet-", 0) == 0;
  const std::string models = std::string(SPLATREL_SOURCE_DIR) + "/../shared/data/gltf";
  const std::string studioDir = std::filesystem::temp_directory_path() / ("splatrel_studio_q_" + std::to_string(::getpid()));
  std::vector<std::string> scenes = {"living_room", "kitchen", "office", "lounge"};
  if (std::filesystem::exists(models + "/SheenChair")) scenes.push_back("studio");
  else WARN("studio left out: no Khronos sample models at " << models);
  for (const std::string& name : scenes) {
    INFO(name);
    const SceneMesh s = loadGltfScene(name == "studio" ? writeStudio(studioDir, models)
                                                       : std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/" + name + ".gltf");
    const std::vector<Relation> rel = deriveRelations(s);
    std::vector<std::string> classes;  // in order of first appearance, as sceneClassVocabulary reads objects.json
    for (const auto& o : s.objects)
      if (std::find(classes.begin(), classes.end(), o.className) == classes.end()) classes.push_back(o.className);
    const std::vector<SegmentationQuery> queries =
        loadSegmentationQueries(std::string(SPLATREL_SOURCE_DIR) + "/assets/queries/" + name + ".json");
    CHECK(queries.size() >= 20);
    int objectRole = 0, skipped = 0;
    // What segmentation answers for `text` on the ground truth (a named side is its class, an open one every other
    // class); false where a noun takes no class without WordNet (skipped).
    auto truthOf = [&](const std::string& text, RelationQueryText& t, std::set<int>& want) {
      t = parseRelationQuery(text, enc, predicates);
      std::string subjectClass, objectClass;
      try {
        if (!t.subject.empty()) subjectClass = matchQueryNoun(t.subject, enc, classes).match.name;
        if (!t.object.empty()) objectClass = matchQueryNoun(t.object, enc, classes).match.name;
      } catch (const std::runtime_error& e) {
        if (wordnet) FAIL(e.what());
        ++skipped;  // a noun only the wordnet encoder takes to a class
        return false;
      }
      for (const Relation& r : rel) {
        const SceneObject &a = s.objects[size_t(r.subject) - 1], &b = s.objects[size_t(r.object) - 1];
        if (std::find(t.predicates.begin(), t.predicates.end(), r.predicate) == t.predicates.end()) continue;
        const bool subjectFits = subjectClass.empty() ? a.className != objectClass : a.className == subjectClass;
        const bool objectFits = objectClass.empty() ? b.className != subjectClass : b.className == objectClass;
        if (subjectFits && objectFits) want.insert(t.answer == QueryRole::Subject ? r.subject : r.object);
      }
      return true;
    };
    for (const auto& q : queries) {
      INFO(q.text);
      RelationQueryText t;
      std::set<int> want;
      if (!truthOf(q.text, t, want)) continue;
      CHECK(std::set<int>(q.answers.begin(), q.answers.end()) == want);
      objectRole += t.answer == QueryRole::Object;
    }
    CHECK(objectRole >= 3);
    // The queries without a true answer: none on the ground truth either.
    const std::vector<std::string> negatives = loadNegativeQueries(std::string(SPLATREL_SOURCE_DIR) + "/assets/queries/" + name + ".json");
    CHECK(negatives.size() >= 10);
    for (const auto& text : negatives) {
      INFO(text);
      RelationQueryText t;
      std::set<int> want;
      if (truthOf(text, t, want)) CHECK(want.empty());
    }
    if (skipped) WARN(name << ": " << skipped << " queries not checked: no WordNet to take their nouns to classes");
  }
  std::filesystem::remove_all(studioDir);
}
