// The simulated teacher (SAM-like masks + LLM answers): noise-free answers equal the ground truth, the rates
// measured independently from the written files match the configured ones within 2 points, same seed same files.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "engine/io/image_io.h"
#include "fields/scene/scene_dataset.h"
#include "fields/scene/scene_graph_drawing.h"
#include "fields/scene/teacher_sim.h"
#include "fields/supervision/llm_answer.h"
#include "fields/supervision/relationship_store.h"
#include "tests/graph_file_checks.h"
#include "tests/gpu_fixture.h"
#include "tests/temp_dir.h"

using namespace splatrel;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

fs::path tempDir(const std::string& name) { return test::freshTempDir("teacher_" + name); }

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

json readJson(const fs::path& p) { return json::parse(slurp(p)); }

// Rates measured from the files alone, against relationships.json and the instance maps.
struct Measured {
  size_t objects = 0, missed = 0, predicates = 0, exact = 0, paraphrased = 0, wrong = 0, maskPixelsWrong = 0;
  size_t marksOutOfOrder = 0, maxMarks = 0;
  double rate(size_t a, size_t b) const { return b ? double(a) / double(b) : 0.0; }
};

Measured measure(const fs::path& dir) {
  json rel = readJson(dir / "relationships.json");
  std::map<std::pair<int, int>, std::set<std::string>> truth;
  for (const auto& r : rel["scans"][0]["relationships"]) truth[{r[0].get<int>(), r[1].get<int>()}].insert(r[3].get<std::string>());
  json tj = readJson(dir / "transforms.json");
  Measured m;
  for (const auto& f : tj["frames"]) {
    json masks = readJson(dir / ("masks/" + fs::path(f["file_path"].get<std::string>()).stem().string() + ".marks.json"));
    json answer = readJson(dir / f["answer_file_path"].get<std::string>());
    int w = 0, h = 0, c = 0, w2 = 0, h2 = 0;
    std::vector<uint16_t> mm = loadPng16((dir / f["mask_file_path"].get<std::string>()).string(), &w, &h, &c);
    std::vector<uint16_t> inst = loadPng16((dir / f["instance_file_path"].get<std::string>()).string(), &w2, &h2, &c);
    REQUIRE(w == w2);
    std::map<int, int> objectOfMark;
    std::map<int, bool> split;
    size_t prevArea = SIZE_MAX;
    for (const auto& k : masks["masks"]) {
      objectOfMark[k["mark"].get<int>()] = k["object_id"].get<int>();
      split[k["mark"].get<int>()] = k["split"].get<bool>();
      if (k["area"].get<size_t>() > prevArea) m.marksOutOfOrder++;
      prevArea = k["area"].get<size_t>();
    }
    m.maxMarks = std::max(m.maxMarks, objectOfMark.size());
    for (size_t p = 0; p < mm.size(); ++p)
      if (mm[p] && objectOfMark[mm[p]] != inst[p]) m.maskPixelsWrong++;
    for (const auto& [mark, obj] : objectOfMark) {
      if (split[mark]) continue;
      m.objects++;
      if (!answer["objects"].contains(std::to_string(mark))) m.missed++;
    }
    for (const auto& r : answer["relationships_affordances"]) {
      auto key = std::make_pair(objectOfMark.at(r["s_id"].get<int>()), objectOfMark.at(r["o_id"].get<int>()));
      const std::set<std::string>& t = truth[key];
      for (const std::string& p : phrasePredicates(r["predicates"].get<std::string>())) {
        m.predicates++;
        if (t.count(p)) {
          m.exact++;
          continue;
        }
        bool para = false;
        for (const auto& tp : t)
          for (const auto& syn : predicateSynonyms(tp)) para |= syn == p;
        para ? m.paraphrased++ : m.wrong++;
      }
    }
  }
  return m;
}

SceneMesh livingRoom() { return loadGltfScene(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/living_room.gltf"); }

}  // namespace

TEST_CASE("noise-free teacher: masks are the instance map and answers are the visible ground truth", "[teacher]") {
  SceneMesh s = livingRoom();
  SceneDatasetOptions o;
  o.views = 12;
  o.width = o.height = 96;
  o.noise = TeacherNoise::none();
  fs::path dir = tempDir("clean");
  writeSceneDataset(test::gpu(), s, o, dir.string());
  Measured m = measure(dir);
  CHECK(m.objects > 50);
  CHECK(m.missed == 0);
  CHECK(m.predicates > 200);
  CHECK(m.exact == m.predicates);
  CHECK(m.maskPixelsWrong == 0);
  CHECK(m.marksOutOfOrder == 0);
  // Every ground-truth relation between two masked objects of a view is in that view's answer.
  json rel = readJson(dir / "relationships.json");
  json tj = readJson(dir / "transforms.json");
  size_t expected = 0;
  for (const auto& f : tj["frames"]) {
    json masks = readJson(dir / ("masks/" + fs::path(f["file_path"].get<std::string>()).stem().string() + ".marks.json"));
    std::set<int> seen;
    for (const auto& k : masks["masks"]) seen.insert(k["object_id"].get<int>());
    for (const auto& r : rel["scans"][0]["relationships"])
      if (seen.count(r[0].get<int>()) && seen.count(r[1].get<int>())) expected++;
  }
  CHECK(m.predicates == expected);
  // The answers read back through the LLM answer parser without a problem.
  size_t parsed = 0;
  for (const auto& f : tj["frames"]) {
    json masks = readJson(dir / ("masks/" + fs::path(f["file_path"].get<std::string>()).stem().string() + ".marks.json"));
    std::set<int> marks;
    for (const auto& k : masks["masks"]) marks.insert(k["mark"].get<int>());
    LlmAnswer a = parseLlmAnswer(slurp(dir / f["answer_file_path"].get<std::string>()), marks, "answer");
    CHECK(a.problems.empty());
    CHECK(a.objects.size() == marks.size());
    for (const auto& r : a.relations) parsed += r.predicates.size();
  }
  CHECK(parsed == m.predicates);
  // The ConceptGraphs-form scene graph holds every object and relationship of relationships.json.
  json cg = readJson(dir / "scene_graph.json");
  CHECK(cg["nodes"].size() == s.objects.size());
  REQUIRE(cg["edges"].size() == rel["scans"][0]["relationships"].size());
  for (size_t k = 0; k < cg["edges"].size(); ++k) {
    const auto& e = cg["edges"][k];
    const auto& r = rel["scans"][0]["relationships"][k];
    CHECK(e["object1"] == r[0]);
    CHECK(e["object2"] == r[1]);
    CHECK(e["object_relation"] == r[3]);
  }
  CHECK(cg["nodes"][0]["object_tag"] == s.objects[0].className);
  test::checkGraphFiles(dir, s.objects.size(), rel["scans"][0]["relationships"].size());
  CHECK(test::gpu().validationMessages() == 0);
  fs::remove_all(dir);
}

TEST_CASE("teacher noise: rates measured from the files are within 2 points of the configured ones", "[teacher][slow]") {
  SceneMesh s = livingRoom();
  SceneDatasetOptions o;
  o.views = 200;  // Bernoulli noise: ~2000 objects and ~4000 predicates put 2 points at about 3 sigma
  o.width = o.height = 96;
  o.noise.seed = 7;
  o.noise.missObject = 0.10f;
  o.noise.paraphrase = 0.30f;
  o.noise.wrong = 0.10f;
  fs::path dir = tempDir("noisy") / "living_room";  // same folder name: the scan name is in some files
  writeSceneDataset(test::gpu(), s, o, dir.string());
  Measured m = measure(dir);
  INFO("objects " << m.objects << " predicates " << m.predicates << " missed " << m.rate(m.missed, m.objects) << " paraphrased "
                  << m.rate(m.paraphrased, m.predicates) << " wrong " << m.rate(m.wrong, m.predicates));
  REQUIRE(m.objects > 1500);
  REQUIRE(m.predicates > 3000);
  CHECK(m.rate(m.missed, m.objects) == Approx(0.10).margin(0.02));
  CHECK(m.rate(m.paraphrased, m.predicates) == Approx(0.30).margin(0.02));
  // A wrong predicate drawn from the vocabulary can by chance be another true predicate of the pair.
  CHECK(m.rate(m.wrong, m.predicates) == Approx(0.10).margin(0.02));
  CHECK(m.maskPixelsWrong == 0);
  // teacher.json reports the same counts the files show.
  json t = readJson(dir / "teacher.json");
  CHECK(t["counts"]["objects_missed"].get<size_t>() == m.missed);
  CHECK(t["counts"]["predicates"].get<size_t>() == m.predicates);
  CHECK(t["measured"]["omitted_for_visibility"].get<double>() > 0.0);

  // Same seed, same files; another seed, other answers.
  fs::path again = tempDir("again") / "living_room", other = tempDir("other") / "living_room";
  writeSceneDataset(test::gpu(), s, o, again.string());
  o.noise.seed = 8;
  writeSceneDataset(test::gpu(), s, o, other.string());
  size_t same = 0, differ = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    fs::path rel = fs::relative(e.path(), dir);
    CHECK(slurp(e.path()) == slurp(again / rel));
    const std::string top = rel.begin()->string();
    if (top == "answers") (slurp(e.path()) == slurp(other / rel) ? same : differ)++;
  }
  CHECK(differ > same);
  for (const auto& d : {dir, again, other}) fs::remove_all(d.parent_path());
}

TEST_CASE("teacher mask noise: splits and merges at the configured rates, marks still ordered by area", "[teacher]") {
  SceneMesh s = livingRoom();
  SceneDatasetOptions o;
  o.views = 30;
  o.width = o.height = 96;
  o.noise = TeacherNoise::none();
  o.noise.splitMask = 0.2f;
  o.noise.mergeMask = 0.1f;
  o.noise.seed = 3;
  fs::path dir = tempDir("masks");
  writeSceneDataset(test::gpu(), s, o, dir.string());
  json t = readJson(dir / "teacher.json");
  const double masks = t["counts"]["masks"].get<double>();
  REQUIRE(masks > 200);
  CHECK(t["measured"]["split_mask"].get<double>() > 0.1);
  CHECK(t["measured"]["merge_mask"].get<double>() > 0.03);
  Measured m = measure(dir);
  CHECK(m.marksOutOfOrder == 0);
  CHECK(m.maskPixelsWrong > 0);  // merged masks cover a neighbour's pixels
  fs::remove_all(dir);
}

TEST_CASE("scene graph drawings name every object and layer supporters below what they hold", "[teacher]") {
  std::vector<GraphNode> nodes = {{1, "1 floor"}, {2, "2 table"}, {3, "3 cup & saucer"}, {4, "4 cup"}};
  std::vector<GraphEdge> edges = {{2, 1, "standing on"}, {3, 2, "standing on"}, {4, 2, "standing on"},
                                  {3, 4, "same as"},     {4, 3, "same as"},     {2, 3, "bigger than"}};
  std::string svg = sceneGraphSvg(nodes, edges, "test");
  CHECK(svg.find("3 cup &amp; saucer") != std::string::npos);
  CHECK(svg.find("1 objects") == std::string::npos);
  CHECK(svg.find("4 objects, 6 relationships; 1 comparative") != std::string::npos);
  auto yOf = [&](const std::string& label) {
    size_t p = svg.find(">" + label + "</text>");
    REQUIRE(p != std::string::npos);
    size_t y = svg.rfind(" y=\"", p);
    return std::stod(svg.substr(y + 4));
  };
  CHECK(yOf("1 floor") > yOf("2 table"));
  CHECK(yOf("2 table") > yOf("4 cup"));
  std::string dot = sceneGraphDot(nodes, edges, "test");
  CHECK(dot.find("n3 -> n2 [label=\"standing on\", style=solid]") != std::string::npos);
  CHECK(dot.find("n2 -> n3 [label=\"bigger than\", style=dotted") != std::string::npos);
}
