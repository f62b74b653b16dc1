#pragma once
// 3D instances of a fitted field: modes of the Gaussians' instance embeddings, each split into its spatially
// connected parts (docs/graphs.md has the rule, and why not DBSCAN).
#include <Eigen/Dense>
#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

namespace splatrel {

struct ClusterOptions {
  float minOpacity = 0.02f;  // Gaussians below (activated opacity) take no part: label -1 (thin parts are many faint Gaussians)
  float radius = 0.0f;       // neighbour distance in world units; 0: radiusFactor x the median nearest-neighbour distance
  float radiusFactor = 10.0f;
  float embeddingDistance = 0.7f;  // a Gaussian joins the nearest mode within this distance (unit embeddings; masks are pushed 1 apart)
  int minPoints = 5;               // a mode needs at least this many samples within half that distance
  size_t samples = 4000;           // evenly spaced Gaussians the modes of a round are found from
  int rounds = 4;                  // rounds of mode finding, each on the Gaussians no mode holds yet
  bool mergeFragments = true;      // adjacent parts of one class with mean embeddings within embeddingDistance / 2 joined
  float mixDistance =
      0.35f;            // a part whose embedding lies this near the mixtures of two larger touching parts' is split between them (0: off)
  size_t minSize = 15;  // clusters with fewer Gaussians are dissolved (label -1)
};

struct InstanceClusters {
  std::vector<int> label;                      // per Gaussian: its cluster, or -1
  std::vector<std::vector<uint32_t>> members;  // per cluster, ascending Gaussian ids; clusters by size, largest first
  float radius = 0.0f;                         // the neighbour distance used
  int modes = 0;                               // embedding modes found (before the spatial split)
};

// positions: N points; embeddings: D x N, unit columns; opacity: N activated opacities. Deterministic: the same
// inputs give the same clusters (samples and points in index order, clusters numbered by size, ties by discovery).
// `classes` (optional, N): a label per Gaussian (e.g. its nearest class by the semantic head); parts then also
// split where it changes, so that a small object whose embedding sits near its support's (a mouse on a table)
// stays apart when the semantic head tells them apart.
InstanceClusters clusterInstances(const std::vector<glm::vec3>& positions, const Eigen::MatrixXf& embeddings,
                                  const std::vector<float>& opacity, const ClusterOptions& options,
                                  const std::vector<int>* classes = nullptr);

// Gaussians whose own class (`classes`, e.g. the semantic head's nearest class) differs from their cluster's
// majority class move to the cluster of the nearest point within the radius whose cluster has that majority class
// (a strip of table inside a mouse's cluster goes to the table). With `classScores` (classes x N, e.g. cosines) a
// point moves only where its score for its own class beats its cluster's class by at least `minGap` (a table leg's
// Gaussians that the head finds a little more "table" than "table leg" stay). One pass on the clusters as given;
// clusters then renumbered by size, empty ones removed. Returns the number of points moved.
size_t refineByClass(const std::vector<glm::vec3>& positions, const std::vector<int>& classes, InstanceClusters& clusters,
                     const Eigen::MatrixXf* classScores = nullptr, float minGap = 0.0f);

// The distance from unit vector p to the shorter great-circle arc between unit vectors a and b (the normalized
// mixtures of a and b): to the arc's nearest point where p projects between them, else to the nearer end.
float distanceToArc(const Eigen::VectorXf& p, const Eigen::VectorXf& a, const Eigen::VectorXf& b);

// The neighbour distance the options give: their radius, else radiusFactor x the median nearest-neighbour distance
// of the Gaussians taking part (opacity >= minOpacity).
float clusterRadius(const std::vector<glm::vec3>& positions, const std::vector<float>& opacity, const ClusterOptions& options);

// The median distance from a point to its nearest other point at a distance above 0 (copies do not count), over up
// to `samples` evenly spaced points (0 when there are fewer than two points).
float medianNearestDistance(const std::vector<glm::vec3>& positions, const std::vector<uint8_t>& use, size_t samples = 4096);

}  // namespace splatrel
