// Every input reader against its seed corpus and deterministic mutations of it (tests/fuzz/fuzz_targets.h): each
// input loads or is refused with a message naming the file; never a raw library error, a crash or (in the
// sanitizer build) a memory error. The libFuzzer runs go further (tests/fuzz/README.md); their findings land here as
// seeds or fixes.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>

#include "tests/fuzz/fuzz_targets.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;

TEST_CASE("fuzz replay: every reader's seeds load and 300 mutations of each are loaded or refused naming the file", "[fuzz]") {
  const int mutations = std::getenv("SPLATREL_FUZZ_MUTATIONS") ? std::atoi(std::getenv("SPLATREL_FUZZ_MUTATIONS")) : 300;
  size_t runs = 0;
  std::map<std::string, int> refusedPerTarget;
  const char* only = std::getenv("SPLATREL_FUZZ_TARGET");  // one target alone (debugging)
  for (const auto& t : splatrel::fuzz::fuzzTargets()) {
    if (only && t.name != only) continue;
    INFO("target " << t.name);
    const fs::path dir = splatrel::test::freshTempDir("fuzz_" + t.name);
    t.prepare(dir.string());
    const std::vector<std::string> seeds = t.seeds();
    REQUIRE(!seeds.empty());
    for (const auto& s : seeds) CHECK(splatrel::fuzz::runFuzzInput(t, dir.string(), s) == "");
    uint64_t rng = 0x9E3779B97F4A7C15ull ^ std::hash<std::string>()(t.name);
    int refused = 0;
    for (int k = 0; k < mutations; ++k) {
      const std::string input = splatrel::fuzz::mutate(seeds[size_t(k) % seeds.size()], rng);
      if (const char* dump = std::getenv("SPLATREL_FUZZ_DUMP"))  // every input as a file (debugging)
        std::ofstream(fs::path(dump) / (t.name + "_" + std::to_string(k)), std::ios::binary) << input;
      bool wasRefused = false;
      const std::string bad = splatrel::fuzz::runFuzzInput(t, dir.string(), input, &wasRefused);
      INFO("mutation " << k << " (" << input.size() << " bytes)");
      CHECK(bad == "");
      ++runs;
      refused += wasRefused;  // a mutation that loads is fine, but a target that refuses nothing is not fuzzed
    }
    refusedPerTarget[t.name] = refused;
    CHECK(refused > 0);
    fs::remove_all(dir);
  }
  if (!only) CHECK(runs >= size_t(mutations) * 10);
}

TEST_CASE("a glTF whose node names a missing mesh, or reaches a node twice, is refused naming the file and the node", "[fuzz]") {
  const fs::path dir = splatrel::test::freshTempDir("fuzz_gltf_cases");
  const auto& t = splatrel::fuzz::fuzzTarget("gltf");
  const std::string seed = t.seeds()[0];
  struct Case {
    std::string from, to, says;
  };
  for (const Case& c :
       {Case{R"("name": "tri", "mesh": 0)", R"("name": "tri", "mesh": 5)", "node 0 ('tri') names mesh 5, the file has 1 meshes"},
        Case{R"("children": [])", R"("children": [0])", "node 0 ('tri') is reached twice"},
        Case{R"("indices": 1)", R"("indices": 7)", "indices accessor out of bounds"},
        Case{R"("material": 0)", R"("material": 3)", "names material 3"}}) {
    std::string text = seed;
    const size_t at = text.find(c.from);
    REQUIRE(at != std::string::npos);
    text.replace(at, c.from.size(), c.to);
    std::ofstream(dir / "scene.gltf") << text;
    INFO(c.to);
    try {
      t.read(dir.string());
      FAIL("loaded");
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      INFO(what);
      CHECK(what.find((dir / "scene.gltf").string()) != std::string::npos);
      CHECK(what.find(c.says) != std::string::npos);
    }
  }
  fs::remove_all(dir);
}
