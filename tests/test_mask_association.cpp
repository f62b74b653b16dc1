// Instances from multi-view mask association on hand-built observations with known objects.
#include <catch2/catch.hpp>

#include <map>
#include <set>
#include <vector>

#include "fields/graph/mask_association.h"

using namespace splatrel;

namespace {
// A floor (400 Gaussians), a table on it (300) and a cup on the table (60), seen by 6 views, each numbering its
// masks its own way. View 3's teacher merged the cup into the table's mask; view 4 masks no cup (too small);
// view 5 split the floor into two masks (300 / 100). Every Gaussian is repeated `copies` times (a denser fit of
// the same scene). truth: the object of each Gaussian.
struct Scene {
  MaskObservations obs;
  std::vector<float> opacity;
  std::vector<int> truth;
};
Scene scene(int copies) {
  Scene s;
  std::vector<int> base;
  for (int i = 0; i < 400; ++i) base.push_back(0);
  for (int i = 0; i < 300; ++i) base.push_back(1);
  for (int i = 0; i < 60; ++i) base.push_back(2);
  for (int b : base)
    for (int c = 0; c < copies; ++c) s.truth.push_back(b);
  const size_t N = s.truth.size();
  s.obs.gaussians = N;
  s.opacity.assign(N, 0.8f);
  // Per view: the local mask of each object (0: visible, no mask).
  const int local[6][3] = {{1, 2, 3}, {3, 1, 2}, {2, 3, 1}, {1, 2, 2}, {2, 1, 0}, {1, 3, 4}};
  for (int v = 0; v < 6; ++v) {
    std::vector<int16_t> of(N, -1);
    size_t floorSeen = 0;
    for (size_t i = 0; i < N; ++i) {
      const int o = s.truth[i];
      if (v == 2 && o == 0 && (i / size_t(copies)) % 2 == 0) continue;  // view 2 sees half of the floor
      int m = local[v][o];
      if (v == 5 && o == 0) m = floorSeen++ < size_t(300 * copies) ? 1 : 2;
      of[i] = int16_t(m);
    }
    s.obs.maskOf.push_back(of);
    s.obs.masks.push_back(v == 5 ? 4 : 3);
  }
  return s;
}

// The objects of each instance (by majority) and how pure it is.
std::map<int, int> objectsOf(const InstanceClusters& c, const std::vector<int>& truth) {
  std::map<int, int> out;
  for (size_t k = 0; k < c.members.size(); ++k) {
    std::map<int, size_t> n;
    for (uint32_t i : c.members[k]) n[truth[i]]++;
    int best = -1;
    size_t most = 0;
    for (const auto& [o, x] : n)
      if (x > most) most = x, best = o;
    CHECK(most == c.members[k].size());  // pure
    out[int(k)] = best;
  }
  return out;
}
}  // namespace

TEST_CASE("mask association: one instance per object through merged, missing and split masks", "[graph]") {
  const Scene s = scene(1);
  const InstanceClusters c = associateMasks(s.obs, s.opacity);
  REQUIRE(c.members.size() == 3);
  const std::map<int, int> obj = objectsOf(c, s.truth);
  CHECK(std::set<int>{obj.at(0), obj.at(1), obj.at(2)} == std::set<int>{0, 1, 2});
  CHECK(c.members[0].size() == 400);  // the floor, whole despite view 5's split
  CHECK(c.members[1].size() == 300);
  CHECK(c.members[2].size() == 60);  // the cup, apart from the table despite view 3's merged mask
  for (size_t i = 0; i < s.truth.size(); ++i) CHECK(c.label[i] >= 0);
  // The same inputs, the same instances.
  const InstanceClusters again = associateMasks(s.obs, s.opacity);
  CHECK(again.label == c.label);
}

TEST_CASE("mask association: a mask over two objects joins one of them, never both (no two masks of one view in an object)", "[graph]") {
  // Objects A (200) and B (200) apart in views 0-3; view 4's mask covers both: half of it is each.
  MaskObservations obs;
  obs.gaussians = 400;
  std::vector<int> truth(400);
  for (size_t i = 200; i < 400; ++i) truth[i] = 1;
  for (int v = 0; v < 5; ++v) {
    std::vector<int16_t> of(400);
    for (size_t i = 0; i < 400; ++i) of[i] = int16_t(v == 4 ? 1 : 1 + truth[i]);
    obs.maskOf.push_back(of);
    obs.masks.push_back(v == 4 ? 1 : 2);
  }
  const InstanceClusters c = associateMasks(obs, std::vector<float>(400, 1.0f));
  REQUIRE(c.members.size() == 2);
  CHECK(c.members[0].size() == 200);
  CHECK(c.members[1].size() == 200);
  CHECK(c.label[0] != c.label[399]);
}

TEST_CASE("mask association: the instances do not depend on the Gaussian count", "[graph]") {
  const Scene a = scene(1), b = scene(12);
  MaskAssociationOptions o;
  o.samples = 2000;  // fewer samples than Gaussians in b: the masks are compared on a subset
  const InstanceClusters ca = associateMasks(a.obs, a.opacity, o), cb = associateMasks(b.obs, b.opacity, o);
  REQUIRE(ca.members.size() == 3);
  REQUIRE(cb.members.size() == 3);
  for (size_t k = 0; k < 3; ++k) CHECK(cb.members[k].size() == 12 * ca.members[k].size());
  CHECK(objectsOf(ca, a.truth) == objectsOf(cb, b.truth));
}

TEST_CASE("mask association: the view rule, the vote and the size filter, faint Gaussians take no part", "[graph]") {
  Scene s = scene(1);
  // A low containment lets view 3's merged mask pass for the cup's masks too (it holds them all, they hold a
  // sixth of it), but the table's component holds a mask of every view the cup's does: they stay apart.
  MaskAssociationOptions loose;
  loose.containment = 0.1f;
  CHECK(associateMasks(s.obs, s.opacity, loose).members.size() == 3);
  // Faint Gaussians are left out; one seen inside a mask of one view only joins its object, unless two votes are
  // asked for.
  s.opacity[0] = 0.01f;
  for (size_t v = 1; v < s.obs.maskOf.size(); ++v) s.obs.maskOf[v][1] = -1;
  CHECK(associateMasks(s.obs, s.opacity).label[1] == associateMasks(s.obs, s.opacity).label[2]);
  MaskAssociationOptions two;
  two.minVotes = 2;
  const InstanceClusters c = associateMasks(s.obs, s.opacity, two);
  CHECK(c.label[0] == -1);
  CHECK(c.label[1] == -1);
  CHECK(c.label[2] >= 0);
  CHECK(c.members[0].size() == 398);
  // Objects below the minimum size are dropped.
  MaskAssociationOptions big;
  big.minSize = 100;
  CHECK(associateMasks(s.obs, s.opacity, big).members.size() == 2);
  // Observations of another model are refused.
  s.opacity.pop_back();
  CHECK_THROWS_AS(associateMasks(s.obs, s.opacity), std::invalid_argument);
}

TEST_CASE("mask association: stretches of one wall no view links are joined, two walls some view tells apart are not", "[graph]") {
  // Four clusters of 20 Gaussians on a line along x: A [0, 1], B [1, 2] (the same wall, never seen together),
  // C [2, 3] (another wall, same class, seen apart from B in view 2), D [3, 4] (a door, another class).
  MaskObservations obs;
  const size_t N = 80;
  obs.gaussians = N;
  std::vector<glm::vec3> pos(N);
  std::vector<int> cls(N, 0);
  InstanceClusters cl;
  cl.label.assign(N, -1);
  cl.members.resize(4);
  for (size_t i = 0; i < N; ++i) {
    const size_t k = i / 20;
    pos[i] = glm::vec3(float(k) + float(i % 20) / 19.0f, 0.0f, 0.0f);
    cls[i] = k == 3 ? 1 : 0;
    cl.label[i] = int(k);
    cl.members[k].push_back(uint32_t(i));
  }
  // View 0 sees A (mask 1), view 1 sees B (mask 1), view 2 sees B and C in two masks, view 3 sees C and D in one.
  const int local[4][4] = {{1, -1, -1, -1}, {-1, 1, -1, -1}, {-1, 1, 2, -1}, {-1, -1, 1, 1}};
  for (int v = 0; v < 4; ++v) {
    std::vector<int16_t> of(N, -1);
    for (size_t i = 0; i < N; ++i) of[i] = int16_t(local[v][i / 20]);
    obs.maskOf.push_back(of);
    obs.masks.push_back(2);
  }
  InstanceClusters joined = cl;
  CHECK(joinFragments(obs, pos, cls, joined) == 1);
  REQUIRE(joined.members.size() == 3);
  CHECK(joined.members[0].size() == 40);  // A + B, renumbered first by size
  CHECK(joined.label[0] == joined.label[39]);
  CHECK(joined.label[39] != joined.label[40]);  // C stays apart: view 2 put it apart from B
  CHECK(joined.label[60] != joined.label[40]);  // D: another class
  // Boxes that do not touch are not joined: move B away.
  for (size_t i = 20; i < 40; ++i) pos[i].y = 5.0f;
  joined = cl;
  CHECK(joinFragments(obs, pos, cls, joined) == 0);
  CHECK(joined.members.size() == 4);
  // Off.
  MaskAssociationOptions off;
  off.fragmentGap = -1.0f;
  joined = cl;
  CHECK(joinFragments(obs, pos, cls, joined, off) == 0);
}

TEST_CASE("mask association: a small object's masks link across views however many Gaussians its room has", "[graph]") {
  // A floor of 20000 Gaussians and a lid of 30 on it, seen by 6 views; each view sees a different 12 of the lid's
  // Gaussians (half of them seen by the view before too). Compared on 2000 evenly spread Gaussians alone,
  // each lid mask has two or three of them, too few to link (minShared), and the lid falls apart into fragments
  // under the size filter; about 200 per mask link them.
  const size_t floor = 20000, lid = 30, N = floor + lid;
  MaskObservations obs;
  obs.gaussians = N;
  for (int v = 0; v < 6; ++v) {
    std::vector<int16_t> of(N, 1);
    for (size_t j = 0; j < lid; ++j) of[floor + j] = (j + size_t(v) * 6) % lid < 12 ? int16_t(2) : int16_t(-1);
    obs.maskOf.push_back(of);
    obs.masks.push_back(2);
  }
  const std::vector<float> opacity(N, 0.8f);
  MaskAssociationOptions few;
  few.samples = 2000;
  few.samplesPerMask = 0;
  const InstanceClusters sparse = associateMasks(obs, opacity, few);
  REQUIRE(sparse.members.size() == 1);  // the floor only
  CHECK(sparse.members[0].size() == floor);
  MaskAssociationOptions perMask = few;
  perMask.samplesPerMask = 200;
  const InstanceClusters linked = associateMasks(obs, opacity, perMask);
  REQUIRE(linked.members.size() == 2);
  CHECK(linked.members[0].size() == floor);
  CHECK(linked.members[1].size() == lid);
  // The floor's own links are unchanged by the lid's extra samples.
  for (size_t i = 0; i < floor; ++i) REQUIRE(linked.label[i] == 0);
}

TEST_CASE("mask association: two walls are not linked through the slivers each view sees of the other", "[graph]") {
  // Walls A and B (1000 Gaussians each) meet at a corner; views 0-2 face A, views 3-5 face B, and none sees both
  // apart. Near the corner 20 Gaussians of B fall into A's mask in views 0-2 (within the depth tolerance) and 20 of
  // A into B's mask in views 3-5; each view sees of the other wall only those 40. By shares alone the two walls'
  // masks hold all of what the other's view sees of them and link; 40 Gaussians are 4% of either mask.
  const size_t wall = 1000, sliver = 20, N = 2 * wall;
  MaskObservations obs;
  obs.gaussians = N;
  auto isSliver = [&](size_t i) { return (i < wall && i >= wall - sliver) || (i >= wall && i < wall + sliver); };
  for (int v = 0; v < 6; ++v) {
    std::vector<int16_t> of(N, -1);
    const bool facesA = v < 3;
    for (size_t i = 0; i < N; ++i)
      if ((i < wall) == facesA || isSliver(i)) of[i] = 1;
    obs.maskOf.push_back(of);
    obs.masks.push_back(1);
  }
  const std::vector<float> opacity(N, 0.8f);
  MaskAssociationOptions shares;
  shares.minOverlap = 0;
  CHECK(associateMasks(obs, opacity, shares).members.size() == 1);
  const InstanceClusters c = associateMasks(obs, opacity);  // the default asks 20% of the smaller mask
  REQUIRE(c.members.size() == 2);
  CHECK(c.members[0].size() + c.members[1].size() == N);
  CHECK(c.members[1].size() >= wall - sliver);  // a sliver's Gaussian with as many votes for each goes to the lower mask id
  CHECK(c.label[0] != c.label[N - 1]);
}
