// Scene graphs: the instance clustering on synthetic point sets with known answers, the vocabulary files.
#include <catch2/catch.hpp>

#include <fstream>
#include <random>
#include <set>

#include "fields/graph/instance_clusters.h"
#include "fields/graph/scene_graph_builder.h"
#include "tests/temp_dir.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
// Points on k objects: surface samples of boxes (spacing ~0.02), each box with its own unit embedding plus noise;
// boxes 0 and 1 touch (same space, different embeddings), box 2 stands apart, box 3 is tiny. Sparse floaters
// everywhere. truth: the box of each point, -1 for floaters.
struct Synthetic {
  std::vector<glm::vec3> p;
  Eigen::MatrixXf e;
  std::vector<float> opacity;
  std::vector<int> truth;
};
Synthetic synthetic(uint32_t seed, size_t tinyPoints) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> n(0.0f, 1.0f);
  const int D = 8;
  std::vector<Eigen::VectorXf> dirs;
  for (int k = 0; k < 4; ++k) {
    Eigen::VectorXf v = Eigen::VectorXf::Zero(D);
    v(k) = 1.0f;
    dirs.push_back(v);
  }
  struct Box {
    glm::vec3 lo, hi;
    size_t count;
  };
  const Box boxes[4] = {{{0, 0, 0}, {0.4f, 0.4f, 0.4f}, 2400},
                        {{0.4f, 0, 0}, {0.7f, 0.3f, 0.3f}, 1400},
                        {{1.5f, 0, 0}, {1.8f, 0.5f, 0.2f}, 1600},
                        {{0.9f, 0.9f, 0.9f}, {0.95f, 0.95f, 0.95f}, tinyPoints}};
  Synthetic s;
  std::vector<Eigen::VectorXf> cols;
  for (int b = 0; b < 4; ++b) {
    for (size_t i = 0; i < boxes[b].count; ++i) {
      glm::vec3 x = boxes[b].lo + glm::vec3(u(rng), u(rng), u(rng)) * (boxes[b].hi - boxes[b].lo);
      const int face = int(u(rng) * 6) % 6;  // onto a face: a surface, as splats are
      x[face % 3] = face < 3 ? boxes[b].lo[face % 3] : boxes[b].hi[face % 3];
      s.p.push_back(x);
      Eigen::VectorXf v = dirs[size_t(b)];
      for (int k = 0; k < D; ++k) v(k) += 0.05f * n(rng);
      cols.push_back(v.normalized());
      s.opacity.push_back(0.5f + 0.5f * u(rng));
      s.truth.push_back(b);
    }
  }
  for (int i = 0; i < 60; ++i) {  // floaters: random place, random embedding
    s.p.push_back(glm::vec3(u(rng) * 2 - 0.2f, u(rng) * 1.2f, u(rng) * 1.2f));
    Eigen::VectorXf v(D);
    for (int k = 0; k < D; ++k) v(k) = n(rng);
    cols.push_back(v.normalized());
    s.opacity.push_back(u(rng));
    s.truth.push_back(-1);
  }
  s.e.resize(D, Eigen::Index(cols.size()));
  for (size_t i = 0; i < cols.size(); ++i) s.e.col(Eigen::Index(i)) = cols[i];
  return s;
}
}  // namespace

TEST_CASE("instance clusters: boxes told apart by space and embedding, floaters left out, same input same clusters", "[graph]") {
  const Synthetic s = synthetic(3, 80);
  ClusterOptions o;
  const InstanceClusters c = clusterInstances(s.p, s.e, s.opacity, o);
  REQUIRE(c.members.size() == 4);
  CHECK(c.radius > 0.0f);
  CHECK(c.radius < 0.2f);
  // Clusters by size: box 0 (2400), box 2 (1600), box 1 (1400), box 3 (80).
  const int expect[4] = {0, 2, 1, 3};
  for (size_t k = 0; k < 4; ++k) {
    INFO("cluster " << k);
    size_t right = 0;
    for (uint32_t i : c.members[k]) right += s.truth[i] == expect[k];
    CHECK(double(right) / double(c.members[k].size()) >= 0.99);
    size_t ofBox = size_t(std::count(s.truth.begin(), s.truth.end(), expect[k]));
    CHECK(double(right) / double(ofBox) >= 0.95);
    CHECK(std::is_sorted(c.members[k].begin(), c.members[k].end()));
  }
  size_t floatersIn = 0;
  for (size_t i = 0; i < s.truth.size(); ++i) floatersIn += s.truth[i] < 0 && c.label[i] >= 0;
  CHECK(floatersIn <= 3);
  // Deterministic.
  const InstanceClusters again = clusterInstances(s.p, s.e, s.opacity, o);
  CHECK(again.label == c.label);
  // A cluster below minSize is dissolved; transparent points take no part.
  o.minSize = 100;
  const InstanceClusters big = clusterInstances(s.p, s.e, s.opacity, o);
  CHECK(big.members.size() == 3);
  std::vector<float> clear(s.opacity.size(), 0.01f);
  CHECK(clusterInstances(s.p, s.e, clear, ClusterOptions{}).members.empty());
  // Mismatched inputs are refused.
  CHECK_THROWS(clusterInstances(s.p, s.e.leftCols(10), s.opacity, o));
}

TEST_CASE("vocabulary files: phrases per line, comments and blanks skipped, duplicates and empty files refused", "[graph]") {
  const fs::path dir = test::freshTempDir("vocab");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream((dir / name).string()) << text;
    return (dir / name).string();
  };
  CHECK(readVocabularyFile(write("a.txt", "none\n# a comment\n\nstanding on\r\n  lying on \n")) ==
        std::vector<std::string>{"none", "standing on", "lying on"});
  CHECK_THROWS_WITH(readVocabularyFile(write("b.txt", "cup\nplate\ncup\n")), Catch::Contains("b.txt:3") && Catch::Contains("repeats"));
  CHECK_THROWS_WITH(readVocabularyFile(write("c.txt", "# nothing\n\n")), Catch::Contains("no phrase"));
  CHECK_THROWS_WITH(readVocabularyFile((dir / "missing.txt").string()), Catch::Contains("missing.txt"));
}
