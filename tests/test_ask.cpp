// `ask` against a loopback OpenAI-compatible server: success, HTTP errors with retry, malformed answers,
// resume and --redo; then the store built from the answers.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "fields/scene/scene_dataset.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tests/gpu_fixture.h"
#include "tests/temp_dir.h"
#include "tests/loopback_server.h"

using namespace splatrel;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
std::string chatReply(const std::string& content) {
  return json{{"id", "x"}, {"choices", json::array({{{"index", 0}, {"message", {{"role", "assistant"}, {"content", content}}}}})}}.dump();
}
const char* kGood =
    "{\"objects\": {\"1\": \"floor\", \"2\": \"wall\"}, \"relationships_affordances\": "
    "[{\"s_id\": 2, \"o_id\": 1, \"predicates\": \"standing on, attached to\"}]}";
}  // namespace

TEST_CASE("ask: loopback server, retries, malformed answers, resume, redo, then supervise", "[ask]") {
  SceneMesh s = loadGltfScene(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/kitchen.gltf");
  SceneDatasetOptions so;
  so.views = 4;
  so.width = so.height = 64;
  so.teacher = true;
  fs::path dir = test::freshTempDir("ask");
  writeSceneDataset(test::gpu(), s, so, dir.string());
  REQUIRE(writeSetOfMarkImages(dir.string(), 40, [](const std::string&) {}) == 4);

  std::atomic<int> n{0};
  std::atomic<bool> fixed{false};
  test::LoopbackServer server([&](const test::LoopbackServer::Request& r) -> std::pair<int, std::string> {
    int k = n++;
    if (k == 0) return {503, "{\"error\": \"overloaded\"}"};  // retried
    json req = json::parse(r.body, nullptr, false);
    if (req.is_discarded()) return {400, "bad json"};
    // The third image asked gets a refusal until the test "fixes" the model.
    if (k == 3 && !fixed) return {200, chatReply("I'm sorry, I can't tell.")};
    return {200, chatReply(std::string("```json\n") + kGood + "\n```")};
  });
  AskOptions o;
  o.endpoint = server.url("/v1/chat/completions");
  o.model = "test-vision";
  o.apiKey = "sekrit";
  o.backoffSeconds = 0.01;
  o.answersDir = (dir / "llm").string();
  AskReport r = askDataset(dir.string(), o, [](const std::string&) {});
  CHECK(r.asked == 4);
  CHECK(r.failed == 0);
  CHECK(r.unparseable == 1);
  auto reqs = server.requests();
  REQUIRE(reqs.size() == 5);  // 503 + 4 images
  json first = json::parse(reqs[1].body);
  CHECK(reqs[1].path == "/v1/chat/completions");
  CHECK(first["model"] == "test-vision");
  CHECK(first["temperature"] == 0);
  CHECK(first["response_format"]["type"] == "json_object");
  const auto& content = first["messages"][0]["content"];
  CHECK(content[0]["text"].get<std::string>().find("Object Identification") != std::string::npos);
  CHECK(content[1]["image_url"]["url"].get<std::string>().rfind("data:image/png;base64,iVBORw0KGgo", 0) == 0);
  CHECK(reqs[1].headers.find("Authorization: Bearer sekrit") != std::string::npos);
  for (int v = 0; v < 4; ++v) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "frame_%05d", v);
    CHECK(fs::exists(dir / "llm" / (std::string(stem) + ".txt")));
    CHECK(fs::exists(dir / "llm" / (std::string(stem) + ".meta.json")));
  }

  // Resume: everything is answered, nothing is asked.
  AskReport again = askDataset(dir.string(), o, [](const std::string&) {});
  CHECK(again.asked == 0);
  CHECK(again.skipped == 4);
  CHECK(server.requests().size() == 5);
  // --redo asks only the unparseable one again.
  fixed = true;
  o.redo = true;
  AskReport redo = askDataset(dir.string(), o, [](const std::string&) {});
  CHECK(redo.asked == 1);
  CHECK(redo.skipped == 3);
  CHECK(redo.unparseable == 0);
  CHECK(server.requests().size() == 6);

  // The store from these answers: every image has the pair (2 -> 1) with two predicates.
  HashTextEncoder enc;
  SuperviseReport sr;
  RelationshipStore st = buildSupervisionStore(dir.string(), enc, (dir / "llm").string(), 4, 40, &sr);
  std::vector<bool> hasTwoMarks;
  for (int v = 0; v < 4; ++v) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "frame_%05d.json", v);
    std::ifstream f(dir / "som" / stem);
    hasTwoMarks.push_back(json::parse(f)["marks"].size() >= 2);
  }
  const size_t withTwo = size_t(std::count(hasTwoMarks.begin(), hasTwoMarks.end(), true));
  CHECK(withTwo >= 3);
  CHECK(sr.withAnswers == 4);
  CHECK(sr.relations == withTwo);                  // a view with one mask: "unknown mark 2" is reported, not stored
  CHECK(sr.problems.size() == 2 * (4 - withTwo));  // objects.2 and the relation
  CHECK(st.embeddings() == 2);                     // "none" and "attached to, standing on"
  CHECK(st.phrase(1) == "attached to, standing on");
  for (size_t i = 0; i < st.images(); ++i) CHECK(st.pairId(i, 2, 1) == (hasTwoMarks[i] ? 1u : 0u));

  // Three requests in flight: every image answered once, the same files as one at a time.
  AskOptions par = o;
  par.answersDir = (dir / "parallel").string();
  par.jobs = 3;
  par.redo = false;
  const size_t before = server.requests().size();
  AskReport pr = askDataset(dir.string(), par, [](const std::string&) {});
  CHECK(pr.asked == 4);
  CHECK(pr.failed == 0);
  CHECK(server.requests().size() == before + 4);
  for (int v = 0; v < 4; ++v) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "frame_%05d.txt", v);
    std::ifstream a(dir / "parallel" / stem), b(dir / "llm" / stem);
    std::stringstream sa, sb;
    sa << a.rdbuf();
    sb << b.rdbuf();
    CHECK(sa.str() == sb.str());
  }

  // A server that keeps failing: each image is tried `attempts` times, reported, and no answer is written.
  test::LoopbackServer down([](const test::LoopbackServer::Request&) { return std::pair<int, std::string>{502, "bad gateway"}; });
  AskOptions d = o;
  d.endpoint = down.url("/v1/chat/completions");
  d.answersDir = (dir / "down").string();
  d.attempts = 3;
  d.redo = false;
  AskReport failed = askDataset(dir.string(), d, [](const std::string&) {});
  CHECK(failed.failed == 4);
  CHECK(failed.asked == 0);
  CHECK(down.requests().size() == 12);
  REQUIRE(!failed.errors.empty());
  CHECK(failed.errors[0].find("HTTP 502") != std::string::npos);
  CHECK(fs::is_empty(dir / "down"));
  // No server at all: a connection error, not a crash.
  AskOptions none = d;
  none.endpoint = "http://127.0.0.1:1/v1/chat/completions";
  none.attempts = 1;
  CHECK(askDataset(dir.string(), none, [](const std::string&) {}).failed == 4);
  fs::remove_all(dir);
}
