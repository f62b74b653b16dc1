// Scene graphs: the instance clustering on synthetic point sets with known answers, the vocabulary files.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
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

TEST_CASE("instance clusters: a border strip of mixed embeddings joins its neighbours, a small object between them stays", "[graph]") {
  // Boxes 0 and 1 touch at x = 0.4. Where they meet, rendered features mix: a strip of points whose embeddings lie
  // between the two boxes' (weight w of box 0), far enough from both to form a mode of its own. A small cube
  // touching both, with an embedding of its own, is an object.
  Synthetic s = synthetic(5, 80);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> n(0.0f, 1.0f);
  const Eigen::Index D = s.e.rows();
  std::vector<Eigen::VectorXf> cols;
  std::vector<float> weightOf;
  for (int i = 0; i < 240; ++i) {  // the strip: on box 1's top face beside box 0, and box 0's face above it
    const bool top = i % 2 == 0;
    s.p.push_back(top ? glm::vec3(0.4f + 0.06f * u(rng), 0.3f, 0.3f * u(rng)) : glm::vec3(0.4f, 0.3f + 0.06f * u(rng), 0.3f * u(rng)));
    const float w = 0.45f + 0.1f * u(rng);
    Eigen::VectorXf v = Eigen::VectorXf::Zero(D);
    v(0) = w, v(1) = 1.0f - w;
    for (Eigen::Index k = 0; k < D; ++k) v(k) += 0.01f * n(rng);
    cols.push_back(v.normalized());
    weightOf.push_back(w);
    s.opacity.push_back(0.8f);
    s.truth.push_back(10);
  }
  for (int i = 0; i < 120; ++i) {  // the small cube on box 1's top, against box 0's side
    glm::vec3 x = glm::vec3(0.4f, 0.3f, 0.1f) + glm::vec3(u(rng), u(rng), u(rng)) * 0.06f;
    const int face = int(u(rng) * 6) % 6;
    x[face % 3] = face < 3 ? (glm::vec3(0.4f, 0.3f, 0.1f))[face % 3] : (glm::vec3(0.46f, 0.36f, 0.16f))[face % 3];
    s.p.push_back(x);
    Eigen::VectorXf v = Eigen::VectorXf::Zero(D);
    v(4) = 1.0f;
    for (Eigen::Index k = 0; k < D; ++k) v(k) += 0.05f * n(rng);
    cols.push_back(v.normalized());
    weightOf.push_back(-1.0f);
    s.opacity.push_back(0.8f);
    s.truth.push_back(11);
  }
  const Eigen::Index N0 = s.e.cols();
  s.e.conservativeResize(D, N0 + Eigen::Index(cols.size()));
  for (size_t i = 0; i < cols.size(); ++i) s.e.col(N0 + Eigen::Index(i)) = cols[i];
  auto majorityOf = [&](const InstanceClusters& c, size_t k) {
    std::map<int, size_t> votes;
    for (uint32_t i : c.members[k]) votes[s.truth[i]]++;
    return std::max_element(votes.begin(), votes.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
  };
  auto clusterOfTruth = [&](const InstanceClusters& c, int t) {
    for (size_t k = 0; k < c.members.size(); ++k)
      if (majorityOf(c, k) == t) return int(k);
    return -1;
  };
  ClusterOptions off;
  off.mixDistance = 0.0f;
  const InstanceClusters before = clusterInstances(s.p, s.e, s.opacity, off);
  CHECK(clusterOfTruth(before, 10) >= 0);  // without the rule the strip is an instance
  const InstanceClusters c = clusterInstances(s.p, s.e, s.opacity, ClusterOptions{});
  CHECK(clusterOfTruth(c, 10) < 0);
  const int box0 = clusterOfTruth(c, 0), box1 = clusterOfTruth(c, 1), cube = clusterOfTruth(c, 11);
  REQUIRE(box0 >= 0);
  REQUIRE(box1 >= 0);
  REQUIRE(cube >= 0);
  CHECK(c.members.size() == 5);
  // Each strip point went to the box its own embedding is nearer to (clear cases only: the means carry noise).
  size_t strip = 0, right = 0;
  for (size_t i = size_t(N0); i < s.truth.size(); ++i) {
    const float w = weightOf[i - size_t(N0)];
    if (s.truth[i] != 10 || std::abs(w - 0.5f) < 0.01f) continue;
    ++strip;
    right += c.label[i] == (w > 0.5f ? box0 : box1);
  }
  CHECK(double(right) / double(strip) >= 0.95);
  size_t cubeRight = 0;
  for (uint32_t i : c.members[size_t(cube)]) cubeRight += s.truth[i] == 11;
  CHECK(double(cubeRight) / double(c.members[size_t(cube)].size()) >= 0.95);
  CHECK(clusterInstances(s.p, s.e, s.opacity, ClusterOptions{}).label == c.label);
}

TEST_CASE("distance to the arc between two unit vectors", "[graph]") {
  Eigen::Vector3f a(1, 0, 0), b(0, 1, 0), mid = Eigen::Vector3f(1, 1, 0).normalized();
  CHECK(distanceToArc(mid, a, b) == Approx(0.0f).margin(1e-6));
  CHECK(distanceToArc(a, a, b) == Approx(0.0f).margin(1e-6));
  // Above the arc's midpoint by 30 degrees: the chord of 30 degrees.
  const Eigen::Vector3f up = (std::cos(0.5236f) * mid + std::sin(0.5236f) * Eigen::Vector3f(0, 0, 1)).normalized();
  CHECK(distanceToArc(up, a, b) == Approx(2.0f * std::sin(0.2618f)).epsilon(1e-4));
  // Beyond an end (projects outside the arc): the distance to that end.
  const Eigen::Vector3f past = Eigen::Vector3f(1, -0.5f, 0).normalized();
  CHECK(distanceToArc(past, a, b) == Approx((past - a).norm()).epsilon(1e-5));
  // A vector far from both (its own direction): about the chord of 90 degrees.
  CHECK(distanceToArc(Eigen::Vector3f(0, 0, 1), a, b) == Approx(std::sqrt(2.0f)).epsilon(1e-5));
}

TEST_CASE("refine by class: points of another class move to a touching cluster of that class, where the scores say so clearly", "[graph]") {
  // Two clusters on a line of points 0.01 apart: A (x in [0, 1), class 0) and B (x in [1, 1.3), class 1). The
  // first 60 points of B are class 0 (a strip of A's object inside B); 20 of them only barely. Far away a cluster
  // C of class 2 holds points of class 0 with no cluster of class 0 near: they stay.
  std::vector<glm::vec3> p;
  std::vector<int> cls;
  InstanceClusters c;
  c.radius = 0.055f;
  c.members.resize(3);
  for (int i = 0; i < 100; ++i) p.push_back({0.01f * float(i), 0, 0}), cls.push_back(0), c.label.push_back(0);
  for (int i = 0; i < 30; ++i) p.push_back({1.0f + 0.01f * float(i), 0, 0}), cls.push_back(i < 6 ? 0 : 1), c.label.push_back(1);
  for (int i = 0; i < 40; ++i) p.push_back({5.0f + 0.01f * float(i), 0, 0}), cls.push_back(i < 10 ? 0 : 2), c.label.push_back(2);
  for (uint32_t i = 0; i < p.size(); ++i) c.members[size_t(c.label[i])].push_back(i);
  Eigen::MatrixXf scores = Eigen::MatrixXf::Zero(3, Eigen::Index(p.size()));
  for (size_t i = 0; i < p.size(); ++i) scores(cls[i], Eigen::Index(i)) = 0.9f, scores((cls[i] + 1) % 3, Eigen::Index(i)) = 0.1f;
  for (int i = 0; i < 3; ++i) scores(1, 100 + i) = 0.8f;  // three strip points barely class 0 over class 1
  InstanceClusters r = c;
  const size_t moved = refineByClass(p, cls, r, &scores, 0.4f);
  // Only the strip points within the radius of A move (x = 1.00 ... 1.04: five of them), not the barely-ones
  // (1.00, 1.01, 1.02), nor C's.
  CHECK(moved == 2);
  CHECK(r.members.size() == 3);
  CHECK(r.label[103] == r.label[0]);
  CHECK(r.label[104] == r.label[0]);
  CHECK(r.label[100] == r.label[120]);
  CHECK(r.label[105] == r.label[120]);  // x = 1.05: beyond the radius of A's last point (0.99)
  CHECK(r.label[130] == r.label[160]);
  CHECK(r.members[size_t(r.label[0])].size() == 102);
  // Without scores every strip point within reach moves.
  InstanceClusters all = c;
  CHECK(refineByClass(p, cls, all) == 5);
  CHECK(all.label[100] == all.label[0]);
  CHECK_THROWS(refineByClass(std::vector<glm::vec3>(p.begin(), p.begin() + 10), cls, all));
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
