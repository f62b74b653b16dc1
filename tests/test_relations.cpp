// Ground-truth relationships from geometry: a hand-built scene with an exact expected list, and the reviewed
// ground truth of every authored scene (tests/fixtures) against a fresh derivation from assets/scenes.
#include <catch2/catch.hpp>

#include <algorithm>
#include <fstream>
#include <filesystem>
#include <set>
#include <unistd.h>

#include "fields/scene/scene_relations.h"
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
  const std::set<std::string> expected = {
      "table | standing on | floor", "leg | part of | table", "boxA | standing on | table", "boxA | smaller than | table",
      "table | bigger than | boxA", "boxB | standing on | floor", "boxB | smaller than | floor", "floor | bigger than | boxB",
      "boxA | same as | boxB", "boxB | same as | boxA", "picture | hanging on | wall", "switch | attached to | wall",
      "switch | turns on | lamp", "lamp | standing on | table", "lamp | smaller than | table", "table | bigger than | lamp",
      "boxA | close by | lamp", "lamp | close by | boxA"};
  std::set<std::string> got = named(s, deriveRelations(s));
  for (const auto& e : expected) CHECK(got.count(e) == 1);
  for (const auto& g : got) CHECK(expected.count(g) == 1);
  // Lifting boxA off the table removes its support and its comparatives.
  s.objects[4].bboxMin.y += 0.05f;
  s.objects[4].bboxMax.y += 0.05f;
  got = named(s, deriveRelations(s));
  CHECK(got.count("boxA | standing on | table") == 0);
}

TEST_CASE("authored scenes match their reviewed ground truth", "[relations]") {
  const std::string dir = std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes";
  size_t predicates = 0;
  std::set<std::string> allPredicates;
  for (const char* name : {"living_room", "kitchen", "office"}) {
    SceneMesh s = loadGltfScene(dir + "/" + name + ".gltf");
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
    for (const auto& w : want) CHECK(got.count(w) == 1);
    for (const auto& g : got) CHECK(want.count(g) == 1);
    predicates += want.size();
  }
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
