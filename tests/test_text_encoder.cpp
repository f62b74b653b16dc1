// Text encoders: the built-in hash encoder (deterministic, lexically sensible), the table and HTTP encoders
// (round trips through a file and a loopback server, retries, errors), and the on-disk cache.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "fields/supervision/text_encoder.h"
#include "tests/temp_dir.h"
#include "tests/loopback_server.h"

using namespace splatrel;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
fs::path tempDir(const std::string& name) { return test::freshTempDir("enc_" + name); }
std::vector<float> one(TextEncoder& e, const std::string& t) { return e.encode({t}).at(0); }
}  // namespace

TEST_CASE("hash encoder: deterministic unit vectors, stems and shared words bring phrases together", "[encoder]") {
  HashTextEncoder e;
  REQUIRE(e.dim() == 512);
  auto a = one(e, "standing on"), b = one(e, "stands on"), c = one(e, "hanging on");
  CHECK(cosineSimilarity(a, a) == Approx(1.0f).margin(1e-6));
  CHECK(cosineSimilarity(a, b) > cosineSimilarity(a, c));
  CHECK(cosineSimilarity(one(e, "lying on"), one(e, "lies on")) > cosineSimilarity(one(e, "lying on"), one(e, "standing on")));
  CHECK(cosineSimilarity(one(e, "Standing  on!"), a) == Approx(1.0f).margin(1e-6));  // case and punctuation
  // Across runs and builds: FNV-1a feature hashing is fixed, so is this value (recorded when it was written).
  HashTextEncoder e2;
  CHECK(one(e2, "standing on") == a);
  CHECK(cosineSimilarity(a, b) == Approx(0.70674).margin(1e-4));
  CHECK(e.id() == "hash-v2-512");
  // Version 1 (stores built before version 2) gives the same vectors as it always did.
  HashTextEncoder v1(512, 1);
  CHECK(v1.id() == "hash-v1-512");
  CHECK(cosineSimilarity(one(v1, "standing on"), one(v1, "stands on")) == Approx(0.86207).margin(1e-4));
  CHECK(makeTextEncoder("hash-v1")->id() == "hash-v1-512");
  CHECK(makeTextEncoder("hash")->id() == "hash-v2-512");
  // Function words weigh a fifth in version 2: phrases that share only "than" or "on" are far apart, those that
  // share the content word stay close.
  CHECK(cosineSimilarity(one(v1, "higher than"), one(v1, "bigger than")) > 0.4f);
  CHECK(cosineSimilarity(one(e, "higher than"), one(e, "bigger than")) < 0.15f);
  CHECK(cosineSimilarity(one(e, "standing on"), one(e, "standing in")) > 0.8f);
  auto z = one(e, "   ");
  for (float x : z) CHECK(x == 0.0f);
}

TEST_CASE("table encoder: reads JSON lines, normalizes, names the file and phrase on errors", "[encoder]") {
  fs::path d = tempDir("table");
  {
    std::ofstream f(d / "t.jsonl");
    f << "{\"text\": \"standing on\", \"embedding\": [3, 4, 0]}\n\n{\"text\": \"none\", \"embedding\": [0, 0, 2]}\n";
  }
  TableTextEncoder t((d / "t.jsonl").string());
  CHECK(t.dim() == 3);
  auto v = t.encode({"standing on", "none"});
  CHECK(v[0] == std::vector<float>{0.6f, 0.8f, 0.0f});
  CHECK(v[1] == std::vector<float>{0, 0, 1});
  CHECK_THROWS_WITH(t.encode({"lying on"}), Catch::Contains("t.jsonl") && Catch::Contains("\"lying on\""));
  {
    std::ofstream f(d / "bad.jsonl");
    f << "{\"text\": \"a\", \"embedding\": [1, 2]}\n{\"text\": \"b\", \"embedding\": [1, 2, 3]}\n";
  }
  CHECK_THROWS_WITH(TableTextEncoder((d / "bad.jsonl").string()), Catch::Contains("bad.jsonl:2") && Catch::Contains("embedding"));
  CHECK_THROWS_WITH(TableTextEncoder((d / "missing.jsonl").string()), Catch::Contains("missing.jsonl"));
  CHECK_THROWS_WITH(makeTextEncoder("clip"), Catch::Contains("--text-encoder"));
  fs::remove_all(d);
}

TEST_CASE("http encoder: loopback /v1/embeddings round trip, retry after 503, errors, cache on disk", "[encoder]") {
  std::atomic<int> calls{0};
  test::LoopbackServer server([&](const test::LoopbackServer::Request& r) -> std::pair<int, std::string> {
    if (calls++ == 0) return {503, "{\"error\": \"warming up\"}"};
    json req = json::parse(r.body);
    json data = json::array();
    HashTextEncoder h(16);
    int i = 0;
    for (const auto& t : req["input"])
      data.push_back({{"index", i++}, {"embedding", h.encode(std::vector<std::string>{t.get<std::string>()})[0]}});
    std::reverse(data.begin(), data.end());  // the client must use `index`, not the order
    return {200, json{{"data", data}, {"model", req["model"]}}.dump()};
  });
  HttpTextEncoder enc(server.url("/v1/embeddings"), "test-model", 0.01, "k3y");
  auto v = enc.encode({"standing on", "hanging on", "none"});
  HashTextEncoder h(16);
  CHECK(enc.dim() == 16);
  for (int k = 0; k < 3; ++k)
    CHECK(cosineSimilarity(v[k], h.encode({std::vector<std::string>{"standing on", "hanging on", "none"}[k]})[0]) ==
          Approx(1.0f).margin(1e-5));
  auto reqs = server.requests();
  REQUIRE(reqs.size() == 2);  // the 503, then the answer
  CHECK(reqs[1].path == "/v1/embeddings");
  CHECK(json::parse(reqs[1].body)["model"] == "test-model");
  CHECK(reqs[1].headers.find("Authorization: Bearer k3y") != std::string::npos);

  // The cache answers the second time without asking, also from a fresh process (a new object on the same dir).
  fs::path d = tempDir("cache");
  {
    CachedTextEncoder c(std::make_unique<HttpTextEncoder>(server.url("/v1/embeddings"), "test-model", 0.01), d.string());
    auto a = c.encode({"standing on", "none", "standing on"});
    CHECK(c.misses() == 2);
    c.encode({"none"});
    CHECK(c.misses() == 2);
  }
  const size_t before = server.requests().size();
  CachedTextEncoder c2(std::make_unique<HttpTextEncoder>(server.url("/v1/embeddings"), "test-model", 0.01), d.string());
  auto b = c2.encode({"standing on"});
  CHECK(c2.misses() == 0);
  CHECK(server.requests().size() == before);
  CHECK(cosineSimilarity(b[0], v[0]) == Approx(1.0f).margin(1e-6));
  fs::remove_all(d);

  // A server that always fails: a clear error after the retries.
  test::LoopbackServer down([](const test::LoopbackServer::Request&) { return std::pair<int, std::string>{500, "oops"}; });
  HttpTextEncoder bad(down.url("/v1/embeddings"), "m", 0.01);
  CHECK_THROWS_WITH(bad.encode({"x"}), Catch::Contains("HTTP 500"));
  CHECK(down.requests().size() == 4);
}
