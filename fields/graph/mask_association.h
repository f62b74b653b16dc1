#pragma once
// 3D instances from the training views' 2D masks (multi-view mask association): each view's masks are lifted
// onto the Gaussians visible in them, two masks of different views are one object where each holds most of the
// other's Gaussians that its view sees, and every Gaussian joins the object its masks vote for. Nothing depends on
// how many Gaussians there are or on distances in the scene (docs/graphs.md has the rule and the comparison).
#include <glm/glm.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "engine/vulkan/vulkan_context.h"
#include "fields/graph/instance_clusters.h"

namespace splatrel {

// Per view, per Gaussian: -1 not visible in the view, 0 visible outside every mask, k >= 1 inside the view's k-th
// mask (1-based, in the view's own numbering). `masks[v]` is the number of masks of view v.
struct MaskObservations {
  std::vector<std::vector<int16_t>> maskOf;   // views x N
  std::vector<int> masks;                     // per view
  std::vector<std::vector<uint16_t>> markOf;  // per view: the mask file's own mark value of local mask k at [k - 1]
  std::vector<std::string> stems;             // per view: the frame's file stem (the key of its supervision files)
  size_t gaussians = 0;
};

// Renders every view of `views` (colors only) and reads its masks (the frame's mask file of DATA, found by the
// image's stem: a 16-bit id PNG or SAM JSON, smaller masks drawn over larger ones): a Gaussian is visible where
// its center projects onto a pixel on the rendered surface (alpha >= 0.5, |z - depth| <= 2 cm + depthTolerance x z;
// looser than the lifting's 5%: more Gaussians seen in more views link more masks, docs/graphs.md measures it).
// Views without a mask file are skipped; throws when none has one.
MaskObservations observeMasks(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                              const std::vector<View>& views, const std::string& dataDir, float depthTolerance = 0.10f);

struct MaskAssociationOptions {
  float containment = 0.5f;     // masks a, b of two views join where each holds at least this share of the other's Gaussians its view sees
  int minShared = 3;            // ... and they share at least this many sampled Gaussians
  float minOverlap = 0.2f;      // ... and at least this share of the smaller mask's Gaussians (not a sliver of it)
  size_t samples = 20000;       // Gaussians the masks are compared on (spread evenly) ...
  size_t samplesPerMask = 200;  // ... and more where a mask has fewer: about this many of each mask's
  int minVotes = 1;             // a Gaussian joins the object most of its masks belong to, with at least this many of them
  float minOpacity = 0.02f;     // fainter Gaussians take no part (label -1)
  size_t minSize = 15;          // objects with fewer Gaussians are dropped
  float fragmentGap = 0.05f;    // joinFragments: boxes this close (x the larger one's largest side) touch; < 0: off
};

// The instances: `label` per Gaussian (-1 none), `members` by size (largest first), `modes` = the objects the masks
// formed before the size filter. `radius` is left 0 (the caller's contact distance). Deterministic.
InstanceClusters associateMasks(const MaskObservations& obs, const std::vector<float>& opacity, const MaskAssociationOptions& options = {});

// The stretches of one wall, floor or ceiling that no two views connect: an interior view sees a stretch, its
// neighbours other stretches, and where no Gaussian lies in two views' masks the association cannot link them.
// Two objects are joined where (1) the most frequent class of their Gaussians (`nearestClass`) is the same, (2) no
// view puts them into different masks (a view seeing both apart says they are two objects: two walls meeting at
// a corner), and (3) their boxes of centers touch (gap <= fragmentGap x the larger box's largest side). Joined in
// order of gap, never two objects some view put apart; renumbered by size. Returns the joins made.
int joinFragments(const MaskObservations& obs, const std::vector<glm::vec3>& positions, const std::vector<int>& nearestClass,
                  InstanceClusters& clusters, const MaskAssociationOptions& options = {});

}  // namespace splatrel
