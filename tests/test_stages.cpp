// Per-stage tests of the rasterizer's forward, beside the end-to-end ones (gsplat's test_proj / test_isect): the
// projected splats and tile counts against the CPU reference's projection (double precision), the tile lists against the culling rule
// of shaders/tile_cull.glsl evaluated on the host, and the depth and tile sorts (stable, a permutation, the same
// lists from every sort layout).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "engine/raster/raster_layout.h"
#include "engine/raster/reference_rasterizer.h"
#include "engine/raster/splat_rasterizer.h"
#include "tests/gpu_fixture.h"
#include "tests/random_scenes.h"

using namespace splatrel;

namespace {

constexpr double kFloatEps = std::numeric_limits<float>::epsilon();

// ---- The projection in double precision: the CPU reference's (referenceProject), and what it does not keep.
glm::dvec2 meanOf(const RefSplat& s) { return {s.x, s.y}; }
glm::dvec3 conicOf(const RefSplat& s) { return {s.A, s.B, s.C}; }
glm::dvec2 extOf(const RefSplat& s) { return {s.extX, s.extY}; }
// Projected and opaque enough, culled only because its support box misses the image (the reference's last cull).
bool offImage(const RefSplat& s) { return !s.visible && s.extX > 0; }
// Whether the Jacobian was clamped: the mean's x/z or y/z past 1.3 tan(fov/2).
bool jacobianClamped(const RefSplat& s, const Camera& cam) {
  const double lim = double(gpu::FOV_CLAMP) * 0.5;
  return std::abs(s.x - cam.cx) > lim * cam.width || std::abs(s.y - cam.cy) > lim * cam.height;
}
// Condition number of the 2D covariance: the float kernels' relative error in the conic grows with it.
double condition(const RefSplat& s) {
  const double mid = 0.5 * (s.cov.x + s.cov.z), root = std::sqrt(std::max(0.0, mid * mid - (s.cov.x * s.cov.z - s.cov.y * s.cov.y)));
  return (mid + root) / std::max(1e-300, mid - root);
}
// Whether the 3-sigma radius is within 1e-3 of an integer, where float and double may round it up differently.
bool radiusNearInteger(const RefSplat& s) { return std::abs(s.sigmaRadius - std::round(s.sigmaRadius)) < 1e-3; }

// A read-back splat in the reference's terms (its conic, the alpha level from its float opacity).
RefSplat fromDevice(const gpu::Splat2D& d) {
  RefSplat s;
  s.visible = true;
  s.x = d.xy_depth_opacity.x;
  s.y = d.xy_depth_opacity.y;
  s.depth = d.xy_depth_opacity.z;
  s.opacity = d.xy_depth_opacity.w;
  s.A = d.conic_radius.x;
  s.B = d.conic_radius.y;
  s.C = d.conic_radius.z;
  s.extX = d.conic_radius.w;
  s.extY = d.rgb.w;
  return s;
}

// ---- The culling rule (tile_cull.glsl), evaluated another way: tile (tx, ty) of size t holds splat s when the tile
// is in the tile rectangle of its support box and the ellipse d^T K d <= L, L = 1.001 level + 1e-3 with
// level = 2 ln(opacity / (1/255)) (alpha >= 1/255 plus the kernels' rounding margin), meets the rectangle of the
// tile's pixel centers that the splat may draw: those inside the image (a partial last tile column or row ends at
// the image's last center) and inside its support box (widened by the kernels' margin). The kernels intersect the
// ellipse with each row's band; here the minimum of the quadratic form over the rectangle is compared with L.

// Smallest d^T K d (K = [[A, B], [B, C]], positive definite) over the offsets [lo, hi]: 0 when the rectangle holds
// the mean, else on an edge, where the form is a convex quadratic of one variable.
double minFormOverRect(const glm::dvec3& K, const glm::dvec2& lo, const glm::dvec2& hi) {
  if (lo.x <= 0 && hi.x >= 0 && lo.y <= 0 && hi.y >= 0) return 0.0;
  auto form = [&](double x, double y) { return K.x * x * x + 2.0 * K.y * x * y + K.z * y * y; };
  double best = std::numeric_limits<double>::infinity();
  for (double x : {lo.x, hi.x}) best = std::min(best, form(x, std::clamp(-K.y * x / K.z, lo.y, hi.y)));
  for (double y : {lo.y, hi.y}) best = std::min(best, form(std::clamp(-K.y * y / K.x, lo.x, hi.x), y));
  return best;
}

// The tiles (row-major ids on the grid of size t over a width x height image) that the rule gives splat s. `slack`
// widens (> 0) or narrows (< 0) the rule for rounding: L by that fraction, the support box by that fraction plus
// `boxSlack` px.
std::vector<uint32_t> tilesOfSplat(const RefSplat& s, uint32_t t, int width, int height, double slack, double boxSlack = 0.0) {
  std::vector<uint32_t> out;
  const double level = 2.0 * std::log(s.opacity / double(gpu::ALPHA_MIN));
  const double L = (1.001 * level + 1e-3) * (1.0 + slack);
  const glm::dvec2 ext = extOf(s) * (1.0 + slack) + (slack < 0 ? -boxSlack : boxSlack);
  if (!(L > 0) || ext.x < 0 || ext.y < 0) return out;
  const double T = t;
  const uint32_t tilesX = (uint32_t(width) + t - 1) / t, tilesY = (uint32_t(height) + t - 1) / t;
  const glm::dvec2 mean = meanOf(s), lastCenter(width - 0.5, height - 0.5);
  // The support box with the kernels' margin (supportBox in tile_cull.glsl), widened or narrowed like ext.
  const glm::dvec2 box = (extOf(s) + 1e-3 + 1e-6 * (glm::abs(mean) + extOf(s))) * (1.0 + slack) + (slack < 0 ? -boxSlack : boxSlack);
  // Tiles whose pixel area [T k, T k + T) meets [mean - ext, mean + ext].
  const glm::dvec2 lo = glm::max(glm::floor((mean - ext) / T), glm::dvec2(0.0));
  const glm::dvec2 hi = glm::min(glm::floor((mean + ext) / T), glm::dvec2(tilesX - 1.0, tilesY - 1.0));
  for (double ty = lo.y; ty <= hi.y; ++ty)
    for (double tx = lo.x; tx <= hi.x; ++tx) {
      // The tile's pixel centers inside the image and the box, as offsets from the mean.
      const glm::dvec2 first = glm::max(glm::dvec2(T * tx + 0.5, T * ty + 0.5) - mean, -box);
      const glm::dvec2 last = glm::min(glm::min(glm::dvec2(T * tx + T - 0.5, T * ty + T - 0.5), lastCenter) - mean, box);
      if (first.x <= last.x && first.y <= last.y && minFormOverRect(conicOf(s), first, last) <= L)
        out.push_back(uint32_t(ty) * tilesX + uint32_t(tx));
    }
  return out;
}

// ---- One forward and everything the stages leave behind.
struct Stages {
  std::vector<gpu::Splat2D> splats;
  std::vector<uint32_t> counts, lists;
  std::vector<glm::uvec2> ranges;
  uint32_t tile = 0, tilesX = 0, tilesY = 0;
  size_t intersections = 0, visible = 0, candidates = 0;
  bool culledFirst = false;
  std::vector<uint32_t> list(size_t t) const {
    return std::vector<uint32_t>(lists.begin() + ranges[t].x, lists.begin() + std::max(ranges[t].x, ranges[t].y));
  }
};

Stages runStages(const GaussianModel& m, const Camera& cam, int degree, const RasterOptions& options) {
  VulkanContext& ctx = test::gpu();
  GaussianDeviceArrays params(ctx, "stages.");
  params.upload(m);
  SplatRasterizer r(ctx, 0, RasterKernels::Auto, true, options);
  r.forward(cam, params, m.count, degree, glm::vec3(0.0f));
  Stages s;
  s.splats = r.readSplats();
  s.counts = r.readTileCounts();
  s.lists = r.readTileLists(s.ranges);
  s.tile = r.tileSize();
  s.tilesX = (uint32_t(cam.width) + s.tile - 1) / s.tile;
  s.tilesY = (uint32_t(cam.height) + s.tile - 1) / s.tile;
  s.intersections = r.intersections();
  s.visible = r.visibleCount();
  s.candidates = r.candidateCount();
  s.culledFirst = r.culledFirst();
  return s;
}

// Whether this device bins 8x8 when asked (the subgroup kernels with a subgroup that fits an 8-pixel row).
bool binsEight() {
  const VulkanContext& ctx = test::gpu();
  return SplatRasterizer::subgroupKernelsSupported(ctx) && gpu::SMALL_TILE_SIZE % ctx.subgroupSize() == 0;
}

RasterOptions binning(uint32_t tile, bool radixTileSort, uint32_t radixThreads = 0) {
  RasterOptions o;
  o.tileSize = tile;
  o.radixTileSort = radixTileSort;
  o.radixThreads = radixThreads;
  return o;
}

// What is wrong with the lists as lists: ranges inside the list and, the non-empty ones in tile order, covering it
// end to end; one entry per intersection; no Gaussian twice in a tile; each Gaussian in as many tiles as its count.
// Empty when nothing.
std::string listStructureProblem(const Stages& s) {
  std::ostringstream os;
  if (s.ranges.size() != size_t(s.tilesX) * s.tilesY)
    os << "ranges for " << s.ranges.size() << " tiles, grid " << s.tilesX << "x" << s.tilesY << "; ";
  if (s.lists.size() != s.intersections) os << s.lists.size() << " entries for " << s.intersections << " intersections; ";
  size_t next = 0, countSum = 0;
  for (uint32_t c : s.counts) countSum += c;
  if (countSum != s.intersections) os << "tile counts sum to " << countSum << "; ";
  std::vector<uint32_t> listed(s.counts.size(), 0), lastTile(s.counts.size(), ~0u);
  for (size_t t = 0; t < s.ranges.size() && os.tellp() == 0; ++t) {
    const glm::uvec2 r = s.ranges[t];
    if (r.y <= r.x) continue;
    if (r.x != next || r.y > s.lists.size()) os << "tile " << t << " range [" << r.x << ", " << r.y << ") after " << next << "; ";
    next = r.y;
    for (uint32_t i = r.x; i < r.y && i < s.lists.size(); ++i) {
      const uint32_t g = s.lists[i];
      if (g >= s.counts.size()) {
        os << "tile " << t << " lists Gaussian " << g << "; ";
        break;
      }
      if (lastTile[g] == t) os << "tile " << t << " lists Gaussian " << g << " twice; ";
      lastTile[g] = uint32_t(t);
      ++listed[g];
    }
  }
  if (os.tellp() == 0 && next != s.lists.size()) os << "the ranges cover " << next << " of " << s.lists.size() << " entries; ";
  for (size_t g = 0; g < listed.size() && os.tellp() == 0; ++g)
    if (listed[g] != s.counts[g]) os << "Gaussian " << g << " in " << listed[g] << " tiles, count " << s.counts[g] << "; ";
  return os.str();
}

// Gaussians placed by camera-space position: the cases the random scenes leave to chance.
void placeGaussian(GaussianModel& m, size_t i, const Camera& cam, const glm::vec3& pc, float logScale, float opacityLogit) {
  const glm::vec3 pw(glm::inverse(cam.viewmat) * glm::vec4(pc, 1.0f));
  const float q[4] = {1.0f, 0.3f, -0.2f, 0.4f};
  for (int a = 0; a < 3; ++a) {
    m.group(ParamGroup::Means)[3 * i + a] = pw[a];
    m.group(ParamGroup::LogScales)[3 * i + a] = logScale + 0.3f * float(a - 1);  // anisotropic, turned by q
  }
  for (int a = 0; a < 4; ++a) m.group(ParamGroup::Quats)[4 * i + a] = q[a];
  m.group(ParamGroup::OpacityLogits)[i] = opacityLogit;
}

}  // namespace

TEST_CASE("stages: projected splats and tile counts match a double-precision projection", "[stages]") {
  // 100x75: neither side a multiple of 16 or 8, so the last tile column and row are partial.
  const Camera cam = test::testCamera(100, 75);
  const int degree = 3;
  GaussianModel m = test::randomScene(700, 0, 4242, test::SceneKind::Mixed);
  // The edge cases, camera-space positions (x right, y down, z forward; the image spans |x/z| < 0.56, |y/z| < 0.42,
  // the Jacobian clamps past |x/z| = 0.72, |y/z| = 0.54).
  // Clamped: kept, with a conic the Jacobian clamp changes. OffImage: culled by the reference (its box misses the
  // image) while its box lies in the last, partial tile column or row, whose pixel centers past the image edge the
  // tile rule must not count (they are never drawn).
  enum Expect { Kept, Culled, Clamped, OffImage };
  struct Placed {
    glm::vec3 pc;
    float logScale, opacityLogit;
    Expect expect;
    const char* what;
  };
  const Placed placed[] = {
      {{0.0f, 0.0f, -1.0f}, -2.0f, 2.0f, Culled, "behind the camera"},
      {{0.05f, 0.0f, 0.0f}, -2.0f, 2.0f, Culled, "at the camera plane"},
      {{0.0f, 0.01f, 0.1f}, -2.0f, 2.0f, Culled, "before the near plane"},
      {{0.0f, 0.0f, 0.195f}, -1.0f, 2.0f, Culled, "just before the near plane and large"},
      {{0.01f, 0.0f, 0.21f}, -3.0f, 2.0f, Kept, "just past the near plane"},
      {{3.0f, 0.0f, 1.0f}, -4.0f, 2.0f, Culled, "far right"},
      {{-3.0f, 0.0f, 1.0f}, -4.0f, 2.0f, Culled, "far left"},
      {{0.0f, 3.0f, 1.0f}, -4.0f, 2.0f, Culled, "far below"},
      {{0.0f, -3.0f, 1.0f}, -4.0f, 2.0f, Culled, "far above"},
      {{1.2f, 0.0f, 2.0f}, -5.0f, 2.0f, OffImage, "just right of the image in its partial tile column"},
      {{0.0f, 0.92f, 2.0f}, -5.0f, 2.0f, OffImage, "just below the image in its partial tile row"},
      {{1.2f, 0.0f, 2.0f}, -2.0f, 2.0f, Kept, "half off the right edge"},
      {{0.0f, -0.9f, 2.0f}, -2.0f, 2.0f, Kept, "half off the top edge"},
      {{1.8f, 0.0f, 2.0f}, 0.2f, 1.0f, Clamped, "past the x clamp and reaching in"},
      {{-3.0f, 0.3f, 2.0f}, 0.4f, 1.0f, Clamped, "far past the x clamp and reaching in"},
      {{0.0f, 1.6f, 2.0f}, 0.2f, 1.0f, Clamped, "past the y clamp and reaching in"},
      {{1.8f, -1.35f, 1.5f}, 0.3f, 0.5f, Clamped, "past both clamps and reaching in"},
      {{0.0f, 0.0f, 2.0f}, -1.5f, -7.0f, Culled, "transparent (alpha < 1/255)"},
      {{0.0f, 0.0f, 20.0f}, -4.0f, 3.0f, Kept, "far away and small"},
  };
  const size_t base = m.count;
  m.resize(base + std::size(placed));
  for (size_t k = 0; k < std::size(placed); ++k) placeGaussian(m, base + k, cam, placed[k].pc, placed[k].logScale, placed[k].opacityLogit);

  const ReferenceParams ref = ReferenceParams::fromModel(m);
  std::vector<RefSplat> host(m.count);
  for (size_t g = 0; g < m.count; ++g) host[g] = referenceProject(cam, ref, g, degree);
  // The same camera on a 16x larger image, the same pixels where they overlap: its Jacobian clamp is far out.
  Camera unclamped = cam;
  unclamped.width *= 16;
  unclamped.height *= 16;
  // The placed cases are what they say: the culled ones culled by the host, the clamped ones changed by the clamp.
  for (size_t k = 0; k < std::size(placed); ++k) {
    INFO(placed[k].what);
    const RefSplat& h = host[base + k];
    CHECK(h.visible == (placed[k].expect == Kept || placed[k].expect == Clamped));
    if (placed[k].expect == OffImage) CHECK(offImage(h));
    if (placed[k].expect == Clamped) {
      CHECK(jacobianClamped(h, cam));
      const RefSplat free = referenceProject(unclamped, ref, base + k, degree);
      CHECK(!jacobianClamped(free, unclamped));
      CHECK(glm::length(conicOf(free) - conicOf(h)) > 0.05 * glm::length(conicOf(h)));
    }
  }

  std::vector<uint32_t> tiles{gpu::TILE_SIZE};
  if (binsEight()) tiles.push_back(gpu::SMALL_TILE_SIZE);
  for (uint32_t tile : tiles) {
    const Stages s = runStages(m, cam, degree, binning(tile, false));
    INFO("binning " << s.tile << "x" << s.tile);
    REQUIRE(s.tile == tile);
    REQUIRE(s.splats.size() == m.count);
    REQUIRE(s.counts.size() == m.count);
    // Errors relative to their float tolerances (<= 1 passes), the largest over the visible Gaussians:
    // mean and depth: a few roundings of values of their own size (8 eps relative plus 1e-5 px);
    // opacity: one sigmoid in float (4 eps); color: 0.5 plus 16 SH terms, each under 2 (32 eps);
    // conic: its relative error is eps times the covariance's condition number (det = ac - b^2 cancels), 16x;
    // support box: 1e-4 relative, or one whole pixel where the 3-sigma radius sits within 1e-3 of its ceil.
    double worst[6] = {0, 0, 0, 0, 0, 0};
    const char* names[6] = {"mean", "depth", "opacity", "color", "conic", "support box"};
    size_t worstAt[6] = {0, 0, 0, 0, 0, 0};
    size_t visible = 0, culledButCounted = 0, offImageInGrid = 0, ellipseReachesIn = 0, keptButUncounted = 0, countOutside = 0,
           clampedVisible = 0;
    std::ostringstream firstProblem;
    for (size_t g = 0; g < m.count; ++g) {
      const RefSplat& h = host[g];
      const uint32_t count = s.counts[g];
      // Culling: a Gaussian the reference culls touches no tile, also where its support box misses the image but
      // lies in a partial last tile column or row (OffImage above), and where its ellipse reaches into the image
      // past a support box that the 3-sigma square cut (the rasterizers draw nothing outside the box).
      if (!h.visible) {
        offImageInGrid +=
            offImage(h) && h.x + h.extX >= 0 && h.y + h.extY >= 0 && h.x - h.extX <= s.tilesX * s.tile && h.y - h.extY <= s.tilesY * s.tile
                ? 1
                : 0;
        const glm::dvec2 firstCenter(0.5), lastCenter(cam.width - 0.5, cam.height - 0.5);
        ellipseReachesIn += offImage(h) && minFormOverRect(conicOf(h), firstCenter - meanOf(h), lastCenter - meanOf(h)) <
                                               2.0 * std::log(h.opacity / double(gpu::ALPHA_MIN))
                                ? 1
                                : 0;
        if (count != 0 && culledButCounted++ == 0) firstProblem << "Gaussian " << g << " culled by the host has count " << count << "; ";
        continue;
      }
      // The count against the rule on the host's splat, narrowed and widened by the float error of the conic and
      // of the support box (a whole pixel where the radius' ceil may flip).
      const double slack = std::max(1e-4, 16 * kFloatEps * condition(h));
      const bool ceilEdge = radiusNearInteger(h);
      const double boxSlack = 1e-3 + (ceilEdge ? 1.0 : 0.0);
      const size_t atLeast = tilesOfSplat(h, s.tile, cam.width, cam.height, -slack, boxSlack).size();
      const size_t atMost = tilesOfSplat(h, s.tile, cam.width, cam.height, slack, boxSlack).size();
      if ((count < atLeast || count > atMost) && countOutside++ == 0)
        firstProblem << "Gaussian " << g << " count " << count << " outside [" << atLeast << ", " << atMost << "]; ";
      if (count == 0) {
        keptButUncounted += atLeast == 0 ? 1 : 0;  // kept by the box test, reaches no pixel center: fine
        continue;
      }
      ++visible;
      clampedVisible += jacobianClamped(h, cam) ? 1 : 0;
      const RefSplat d = fromDevice(s.splats[g]);
      const glm::dvec3 rgb(s.splats[g].rgb);
      const double conicScale = std::max(std::abs(h.A), std::abs(h.C));
      const double boxTol = 1e-4 * (1.0 + std::max(h.extX, h.extY)) + (ceilEdge ? 1.0 : 0.0);
      const double err[6] = {
          glm::length(meanOf(d) - meanOf(h)) / (1e-5 + 8 * kFloatEps * glm::length(meanOf(h))),
          std::abs(d.depth - h.depth) / (8 * kFloatEps * h.depth),
          std::abs(d.opacity - h.opacity) / (4 * kFloatEps * h.opacity + 1e-12),
          glm::length(rgb - h.rgb) / (32 * kFloatEps),
          glm::length(conicOf(d) - conicOf(h)) / (16 * kFloatEps * condition(h) * conicScale),
          std::max(std::abs(d.extX - h.extX), std::abs(d.extY - h.extY)) / boxTol,
      };
      for (int k = 0; k < 6; ++k)
        if (err[k] > worst[k]) worst[k] = err[k], worstAt[k] = g;
    }
    for (int k = 0; k < 6; ++k) {
      INFO(names[k] << ": worst error / tolerance " << worst[k] << " at Gaussian " << worstAt[k]);
      CHECK(worst[k] <= 1.0);
    }
    INFO(firstProblem.str() << s.intersections << " intersections, visible " << visible << " (past the clamp " << clampedVisible
                            << "), kept by the box but on no tile " << keptButUncounted << ", culled by the box in a partial tile "
                            << offImageInGrid << ", culled by the box with the ellipse reaching in " << ellipseReachesIn);
    CHECK(culledButCounted == 0);
    CHECK(offImageInGrid >= 2);    // the placed OffImage cases
    CHECK(ellipseReachesIn >= 1);  // (this scene has one)
    CHECK(countOutside == 0);
    CHECK(visible > 300);        // the scene is mostly on screen
    CHECK(clampedVisible >= 4);  // the placed clamp cases are among them
    // Every placed case the host keeps is counted by the device (they are all well inside a tile), none it culls.
    for (size_t k = 0; k < std::size(placed); ++k) {
      INFO(placed[k].what);
      CHECK((s.counts[base + k] > 0) == host[base + k].visible);
    }
  }
  CHECK(test::gpu().validationMessages() == 0);
}

TEST_CASE("stages: each tile lists exactly the splats whose ellipse reaches it in depth order", "[stages]") {
  const Camera cam = test::testCamera(100, 75);
  const int degree = 1;
  const GaussianModel m = test::randomScene(1500, 0, 5151, test::SceneKind::Mixed);
  const ReferenceParams ref = ReferenceParams::fromModel(m);
  std::vector<RefSplat> host(m.count);
  for (size_t g = 0; g < m.count; ++g) host[g] = referenceProject(cam, ref, g, degree);

  struct Binning {
    uint32_t tile;
    bool radix;
  };
  std::vector<Binning> binnings{{16, false}, {16, true}};
  if (binsEight()) binnings.insert(binnings.end(), {{8, false}, {8, true}});
  for (const Binning& b : binnings) {
    const Stages s = runStages(m, cam, degree, binning(b.tile, b.radix));
    INFO("binning " << b.tile << "x" << b.tile << ", tile ids by the " << (b.radix ? "radix" : "counting") << " sort");
    REQUIRE(s.tile == b.tile);
    {
      const std::string problem = listStructureProblem(s);
      INFO(problem);
      REQUIRE(problem.empty());
    }
    // The rule on the read-back splats, per tile: what it surely gives (narrowed by 1e-4) must be listed, what is
    // listed must be what it at most gives (widened by 1e-4): only float rounding of the kernels lies between.
    const size_t tiles = s.ranges.size();
    std::vector<std::vector<uint32_t>> surely(tiles), atMost(tiles);
    for (size_t g = 0; g < m.count; ++g) {
      if (s.counts[g] == 0) continue;  // culled: its splat was not written
      const RefSplat d = fromDevice(s.splats[g]);
      for (uint32_t t : tilesOfSplat(d, s.tile, cam.width, cam.height, -1e-4, 1e-4)) surely[t].push_back(uint32_t(g));
      for (uint32_t t : tilesOfSplat(d, s.tile, cam.width, cam.height, 1e-4, 1e-4)) atMost[t].push_back(uint32_t(g));
    }
    size_t missing = 0, extra = 0, misordered = 0, ties = 0, borderline = 0;
    std::ostringstream first;
    std::vector<std::vector<uint32_t>> sortedLists(tiles);  // each tile's Gaussian ids, ascending
    for (size_t t = 0; t < tiles; ++t) {
      std::vector<uint32_t>& listed = sortedLists[t];
      listed = s.list(t);
      for (size_t i = 1; i < listed.size(); ++i) {  // front to back; equal depths in Gaussian order
        const float za = s.splats[listed[i - 1]].xy_depth_opacity.z, zb = s.splats[listed[i]].xy_depth_opacity.z;
        ties += za == zb ? 1 : 0;
        if (!(za < zb || (za == zb && listed[i - 1] < listed[i])) && misordered++ == 0)
          first << "tile " << t << ": Gaussian " << listed[i - 1] << " (z " << za << ") before " << listed[i] << " (z " << zb << "); ";
      }
      std::sort(listed.begin(), listed.end());
      borderline += atMost[t].size() - surely[t].size();
      for (uint32_t g : surely[t])
        if (!std::binary_search(listed.begin(), listed.end(), g) && missing++ == 0)
          first << "tile " << t << " lacks Gaussian " << g << "; ";
      for (uint32_t g : listed)
        if (!std::binary_search(atMost[t].begin(), atMost[t].end(), g) && extra++ == 0)
          first << "tile " << t << " lists Gaussian " << g << " it should not; ";
    }
    // The reference's view: every pixel a Gaussian reaches with alpha clearly >= 1/255 inside its support box
    // (host projection, margins for the float conic) has that Gaussian in its tile's list.
    size_t uncovered = 0, pairs = 0;
    for (size_t g = 0; g < m.count; ++g) {
      const RefSplat& h = host[g];
      if (!h.visible) continue;
      const double slack = std::max(1e-4, 16 * kFloatEps * condition(h));
      const double L = 2.0 * std::log(h.opacity / double(gpu::ALPHA_MIN)) * (1.0 - slack);
      const bool ceilEdge = radiusNearInteger(h);
      const glm::dvec2 ext = extOf(h) - 1e-3 - (ceilEdge ? 1.0 : 0.0);
      const int x0 = std::max(0, int(std::ceil(h.x - ext.x - 0.5))), x1 = std::min(cam.width - 1, int(std::floor(h.x + ext.x - 0.5)));
      const int y0 = std::max(0, int(std::ceil(h.y - ext.y - 0.5))), y1 = std::min(cam.height - 1, int(std::floor(h.y + ext.y - 0.5)));
      for (int py = y0; py <= y1; ++py)
        for (int px = x0; px <= x1; ++px) {
          const glm::dvec2 d = glm::dvec2(px + 0.5, py + 0.5) - meanOf(h);
          if (h.A * d.x * d.x + 2.0 * h.B * d.x * d.y + h.C * d.y * d.y > L) continue;
          ++pairs;
          const std::vector<uint32_t>& listed = sortedLists[size_t(py / int(s.tile)) * s.tilesX + size_t(px / int(s.tile))];
          if (!std::binary_search(listed.begin(), listed.end(), uint32_t(g)) && uncovered++ == 0)
            first << "pixel (" << px << ", " << py << ") reached by Gaussian " << g << " not in its tile's list; ";
        }
    }
    INFO(first.str() << s.intersections << " intersections, " << borderline << " borderline, " << ties << " equal depths, " << pairs
                     << " reached pixels");
    CHECK(missing == 0);
    CHECK(extra == 0);
    CHECK(misordered == 0);
    CHECK(uncovered == 0);
    CHECK(borderline * 1000 <= s.intersections);  // the margins decide almost nothing
    CHECK(pairs > 20000);
  }
  CHECK(test::gpu().validationMessages() == 0);
}

TEST_CASE("stages: the sorts are stable permutations and every sort layout gives the same lists", "[stages]") {
  // A camera without rotation and at z = 0 in depth: a Gaussian's view depth is its mean's z bit for bit, so the
  // scene can hold exact ties. 4500 Gaussians (three radix blocks of 2048 keys) on five depth planes, the plane
  // independent of the index, and every 19th of the first 3000 one float step behind the plane at 2, among them.
  Camera cam = test::testCamera(96, 64);
  cam.viewmat = glm::mat4(1.0f);
  cam.viewmat[3] = glm::vec4(0.05f, -0.02f, 0.0f, 1.0f);
  GaussianModel m = test::randomScene(4500, 0, 777, test::SceneKind::Mixed);
  const float planes[5] = {2.0f, 1.25f, 3.5f, 2.0f * 1.5f, 1.75f};
  const float justBehind = std::nextafter(planes[0], 10.0f);
  std::mt19937 rng(31);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (size_t i = 0; i < m.count; ++i) {
    const float z = i % 19 == 5 && i < 3000 ? justBehind : planes[(i * 7 + i / 11) % 5];
    const glm::vec3 pc(0.55f * z * u(rng), 0.38f * z * u(rng), z);
    placeGaussian(m, i, cam, pc, -2.6f + 0.6f * u(rng), 1.0f + u(rng));
    m.group(ParamGroup::Means)[3 * i + 2] = z;  // exactly
  }

  std::vector<uint32_t> tiles{gpu::TILE_SIZE};
  if (binsEight()) tiles.push_back(gpu::SMALL_TILE_SIZE);
  for (uint32_t tile : tiles) {
    INFO("binning " << tile << "x" << tile);
    // The default layout on this device (on a CPU driver: one-subgroup radix blocks, tile ids by the counting sort).
    const Stages base = runStages(m, cam, 0, binning(tile, false));
    REQUIRE(base.tile == tile);
    {
      const std::string problem = listStructureProblem(base);
      INFO(problem);
      REQUIRE(problem.empty());
    }
    size_t exactDepths = 0;
    for (size_t g = 0; g < m.count; ++g)
      exactDepths += base.counts[g] == 0 || base.splats[g].xy_depth_opacity.z == m.group(ParamGroup::Means)[3 * g + 2] ? 1 : 0;
    REQUIRE(exactDepths == m.count);
    // Each list in (depth, index) order: the stable depth sort, kept by the stable tile sort.
    size_t misordered = 0, ties = 0, ulpPairs = 0, visible = 0;
    std::ostringstream first;
    for (size_t t = 0; t < base.ranges.size(); ++t) {
      const std::vector<uint32_t> listed = base.list(t);
      std::vector<uint32_t> expected = listed;
      std::sort(expected.begin(), expected.end(), [&](uint32_t a, uint32_t b) {
        const float za = base.splats[a].xy_depth_opacity.z, zb = base.splats[b].xy_depth_opacity.z;
        return za < zb || (za == zb && a < b);
      });
      if (listed != expected && misordered++ == 0) {
        size_t i = 0;
        while (listed[i] == expected[i]) ++i;
        first << "tile " << t << " position " << i << ": Gaussian " << listed[i] << " where " << expected[i] << " belongs; ";
      }
      for (size_t i = 1; i < listed.size(); ++i) {
        const float za = base.splats[listed[i - 1]].xy_depth_opacity.z, zb = base.splats[listed[i]].xy_depth_opacity.z;
        ties += za == zb ? 1 : 0;
        ulpPairs += za == planes[0] && zb == justBehind ? 1 : 0;
      }
    }
    for (uint32_t c : base.counts) visible += c > 0 ? 1 : 0;
    INFO(first.str() << visible << " visible, " << base.intersections << " intersections, " << ties << " ties, " << ulpPairs
                     << " one-step pairs");
    CHECK(misordered == 0);
    CHECK(visible > 4000);
    CHECK(ties > base.intersections / 2);      // most neighbours in a list tie: order by index is what is tested
    CHECK(ulpPairs * 2 > base.ranges.size());  // and in most tiles the lowest key bit orders a neighbouring pair

    // The other layouts: the GPU radix layout (256 invocations, shared-memory scans) and tile ids by the radix
    // sort. Stable sorts have one answer: the same list per tile, and with the same tile-sort path the same buffers.
    for (const RasterOptions& o : {binning(tile, false, 256), binning(tile, true), binning(tile, true, 256)}) {
      const Stages other = runStages(m, cam, 0, o);
      INFO("radix invocations per block " << (o.radixThreads ? std::to_string(o.radixThreads) : "default") << ", tile ids by the "
                                          << (o.radixTileSort ? "radix" : "counting") << " sort");
      REQUIRE(other.tile == tile);
      CHECK(listStructureProblem(other).empty());
      CHECK(other.counts == base.counts);
      CHECK(other.intersections == base.intersections);
      size_t differing = 0;
      for (size_t t = 0; t < base.ranges.size() && t < other.ranges.size(); ++t) differing += other.list(t) != base.list(t) ? 1 : 0;
      CHECK(differing == 0);
      if (!o.radixTileSort) {
        CHECK(other.lists == base.lists);
        CHECK(other.ranges == base.ranges);
      }
    }
  }
  CHECK(test::gpu().validationMessages() == 0);
}

TEST_CASE("stages: pixel blends (a host walk of the tile lists) give the rendered features and alpha", "[stages]") {
  VulkanContext& ctx = test::gpu();
  const Camera cam = test::testCamera(100, 75);
  const uint32_t C = 3;
  const GaussianModel m = test::randomScene(1500, C, 6161, test::SceneKind::Mixed);
  std::vector<uint32_t> pixels;
  for (uint32_t p = 0; p < uint32_t(cam.width * cam.height); p += 7) pixels.push_back(p);
  std::vector<uint32_t> tiles{16};
  if (binsEight()) tiles.push_back(8);
  for (uint32_t tile : tiles) {
    INFO("binning " << tile << "x" << tile);
    GaussianDeviceArrays params(ctx, "blends.");
    params.upload(m);
    SplatRasterizer r(ctx, C, RasterKernels::Auto, true, binning(tile, false));
    r.forward(cam, params, m.count, 1, glm::vec3(0.0f));
    REQUIRE(r.tileSize() == tile);
    const std::vector<float> feats = r.readFeatures(), rgbt = r.readRgbT();
    const PixelBlends all = r.readPixelBlends(pixels);
    REQUIRE(all.pixels() == pixels.size());
    double worst = 0, worstAlpha = 0;
    size_t blended = 0;
    for (size_t k = 0; k < pixels.size(); ++k) {
      double a = 0, f[C] = {0, 0, 0};
      for (uint32_t e = all.offsets[k]; e < all.offsets[k + 1]; ++e) {
        a += all.weights[e];
        for (uint32_t c = 0; c < C; ++c) f[c] += all.weights[e] * m.group(ParamGroup::Features)[all.ids[e] * C + c];
      }
      blended += all.offsets[k + 1] > all.offsets[k];
      worstAlpha = std::max(worstAlpha, std::abs(a - (1.0 - rgbt[pixels[k] * 4 + 3])));
      for (uint32_t c = 0; c < C; ++c) worst = std::max(worst, std::abs(f[c] - feats[pixels[k] * C + c]) / (1.0 + std::abs(f[c])));
    }
    INFO(blended << " of " << pixels.size() << " pixels blend something; worst feature error " << worst << ", alpha " << worstAlpha);
    CHECK(blended > pixels.size() / 2);
    CHECK(worst < 1e-4);
    CHECK(worstAlpha < 1e-4);
    // A weight floor leaves out exactly the entries below it, in the same order.
    const PixelBlends some = r.readPixelBlends(pixels, 0.05f);
    std::vector<uint32_t> kept;
    for (size_t e = 0; e < all.ids.size(); ++e)
      if (all.weights[e] >= 0.05f) kept.push_back(all.ids[e]);
    CHECK(some.ids == kept);
    CHECK(some.ids.size() < all.ids.size());
  }
  CHECK_THROWS_AS(walkPixelBlends({}, {}, {}, 16, 100, 75, {0}), std::invalid_argument);
}

TEST_CASE("stages: culling first keeps every Gaussian the projection keeps: the same splats, counts and lists", "[stages]") {
  // CullCandidates bounds each Gaussian's support from its largest scale; ProjectFwd then runs over the candidates
  // only. A Gaussian it dropped that ProjectFwd would keep would change the counts and lists below.
  const Camera base = test::testCamera(64, 48);
  GaussianModel m = test::randomScene(3000, 0, 41);
  const size_t random = m.count;
  // The edge cases: just past each image border with scales that reach in or not, past the Jacobian's clamp, at
  // the near plane, at the opacity cut, behind the camera.
  const float cut = std::log(gpu::ALPHA_MIN / (1.0f - gpu::ALPHA_MIN));
  std::vector<std::tuple<glm::vec3, float, float>> edge;
  for (float z : {0.2f, 0.2001f, 0.21f, 0.5f, 2.0f, 8.0f})
    for (float side : {-1.0f, 1.0f})
      for (float reach : {0.9f, 1.0f, 1.1f, 1.6f, 3.0f})
        for (float ls : {-4.0f, -2.0f, -0.5f, 0.5f}) {
          edge.push_back({glm::vec3(side * reach * 0.5f * 64.0f / base.fx * z, 0.1f * z, z), ls, 2.0f});
          edge.push_back({glm::vec3(0.1f * z, side * reach * 0.5f * 48.0f / base.fy * z, z), ls, 2.0f});
        }
  for (float dlogit : {-1e-3f, 0.0f, 1e-3f}) edge.push_back({glm::vec3(0.0f, 0.0f, 2.0f), -1.0f, cut + dlogit});
  for (float z : {-0.5f, 0.0f, 0.1999f}) edge.push_back({glm::vec3(0.0f, 0.0f, z), 0.5f, 3.0f});
  m.resize(random + edge.size());
  for (size_t i = 0; i < edge.size(); ++i) {
    const auto& [pc, ls, logit] = edge[i];
    placeGaussian(m, random + i, base, pc, ls, logit);
  }
  // The scene seen head on and turned away from it (around the camera's center): most of it to the side or behind.
  for (float yaw : {0.0f, 0.5f, 1.2f, 2.2f, 3.1416f}) {
    Camera cam = base;
    const glm::mat4 turn = glm::rotate(glm::mat4(1.0f), yaw, glm::vec3(0.0f, 1.0f, 0.0f));
    cam.viewmat = turn * base.viewmat;
    for (uint32_t tile : {0u, 16u}) {
      INFO("yaw " << yaw << ", binning " << (tile ? "16x16" : "by the render"));
      RasterOptions off = binning(tile, false), on = off;
      off.candidateCull = CandidateCull::Off;
      on.candidateCull = CandidateCull::On;
      const Stages a = runStages(m, cam, 3, off), b = runStages(m, cam, 3, on);
      REQUIRE(!a.culledFirst);
      REQUIRE(b.culledFirst);
      if (yaw > 1.0f) CHECK(b.candidates < m.count / 2);  // the cull does cull
      CHECK(b.visible == a.visible);
      CHECK(b.intersections == a.intersections);
      CHECK(b.counts == a.counts);
      CHECK(b.lists == a.lists);
      CHECK(b.ranges == a.ranges);
      size_t differ = 0;
      for (size_t g = 0; g < m.count; ++g)
        if (a.counts[g] > 0 && std::memcmp(&a.splats[g], &b.splats[g], sizeof(gpu::Splat2D)) != 0) ++differ;
      CHECK(differ == 0);
    }
  }
  CHECK(test::gpu().validationMessages() == 0);
}

TEST_CASE("stages: culling first keeps the Gaussians at the very edge of what the projection keeps", "[stages]") {
  // Each Gaussian below is moved outward from the image center, by bisection with the full projection, to the last
  // place where ProjectFwd still gives it a tile: round, needle-shaped and flattened, faint and opaque, near and far,
  // toward every border and corner, on images whose size is and is not a multiple of the tile. Culling first must
  // keep every one of them (with the bound's radius scaled by 0.75 it drops some: checked; the trace it takes for
  // the larger eigenvalue leaves it that much room).
  VulkanContext& ctx = test::gpu();
  struct Edge {
    glm::vec3 dir;  // outward, in normalized image coordinates (x / z, y / z)
    float z, ls, logit;
    int shape;  // 0 round, 1 needle, 2 flat
    glm::vec4 quat;
    float lo = 0.0f, hi = 64.0f;  // kept at lo, dropped at hi (in half-widths of the view)
  };
  for (glm::ivec2 size : {glm::ivec2(64, 48), glm::ivec2(70, 45)}) {
    const Camera cam = test::testCamera(size.x, size.y);
    INFO("image " << size.x << "x" << size.y);
    std::vector<Edge> edges;
    const glm::vec4 quats[] = {{1, 0, 0, 0}, {1.0f, 0.3f, -0.2f, 0.4f}, {0.2f, 0.9f, 0.1f, -0.4f}};
    for (float z : {0.25f, 1.0f, 4.0f})
      for (float ls : {-3.0f, -1.5f, 0.0f})
        for (float logit : {-4.5f, 3.0f})
          for (int shape = 0; shape < 3; ++shape)
            for (glm::vec3 d : {glm::vec3(1, 0, 0), glm::vec3(-1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(0, -1, 0), glm::vec3(1, 0.75f, 0),
                                glm::vec3(-1, -0.75f, 0)})
              edges.push_back({d, z, ls, logit, shape, quats[edges.size() % 3]});
    // Needles along x moving along x, in fine steps of scale: ProjectFwd's support is its radius rounded up, so the
    // rounding's slack takes every value from 0 to 1 pixel somewhere among them.
    for (int k = 0; k <= 60; ++k)
      for (float side : {-1.0f, 1.0f}) edges.push_back({glm::vec3(side, 0, 0), 1.0f, -3.5f + 0.04f * float(k), 3.0f, 1, quats[0]});
    GaussianModel m;
    m.resize(edges.size());
    const glm::vec2 half(0.5f * float(size.x) / cam.fx, 0.5f * float(size.y) / cam.fy);  // tan of the half-angles
    auto place = [&](size_t i, float t) {
      const Edge& e = edges[i];
      const glm::vec3 pc(t * half.x * e.dir.x * e.z, t * half.y * e.dir.y * e.z, e.z);
      placeGaussian(m, i, cam, pc, e.ls, e.logit);
      for (int a = 0; a < 3; ++a) {
        float& s = m.group(ParamGroup::LogScales)[3 * i + a];
        if (e.shape == 0) s = e.ls;
        if (e.shape == 1) s = a == 0 ? e.ls : e.ls - 5.0f;
        if (e.shape == 2) s = a == 2 ? e.ls - 5.0f : e.ls;
      }
      for (int a = 0; a < 4; ++a) m.group(ParamGroup::Quats)[4 * i + a] = e.quat[a];
    };
    RasterOptions off, on;
    off.candidateCull = CandidateCull::Off;
    on.candidateCull = CandidateCull::On;
    off.tileSize = on.tileSize = 16;
    SplatRasterizer full(ctx, 0, RasterKernels::Auto, true, off), culling(ctx, 0, RasterKernels::Auto, true, on);
    GaussianDeviceArrays params(ctx, "edge.");
    auto keptByFull = [&](const std::vector<float>& t) {
      for (size_t i = 0; i < edges.size(); ++i) place(i, t[i]);
      params.upload(m);
      full.forward(cam, params, m.count, 0, glm::vec3(0.0f));
      return full.readTileCounts();
    };
    std::vector<float> t(edges.size());
    for (size_t i = 0; i < edges.size(); ++i) t[i] = edges[i].lo;
    std::vector<uint32_t> c = keptByFull(t);
    for (size_t i = 0; i < edges.size(); ++i) REQUIRE(c[i] > 0);  // every one seen at the center
    for (size_t i = 0; i < edges.size(); ++i) t[i] = edges[i].hi;
    c = keptByFull(t);
    size_t unbounded = 0;
    for (size_t i = 0; i < edges.size(); ++i) unbounded += c[i] > 0;
    for (int step = 0; step < 24; ++step) {
      for (size_t i = 0; i < edges.size(); ++i) t[i] = 0.5f * (edges[i].lo + edges[i].hi);
      c = keptByFull(t);
      for (size_t i = 0; i < edges.size(); ++i) (c[i] > 0 ? edges[i].lo : edges[i].hi) = t[i];
    }
    for (size_t i = 0; i < edges.size(); ++i) t[i] = edges[i].lo;
    const std::vector<uint32_t> fullCounts = keptByFull(t);
    culling.forward(cam, params, m.count, 0, glm::vec3(0.0f));
    REQUIRE(culling.culledFirst());
    const std::vector<uint32_t> cullCounts = culling.readTileCounts();
    size_t atEdge = 0, missed = 0;
    for (size_t i = 0; i < edges.size(); ++i) {
      atEdge += fullCounts[i] > 0 && edges[i].hi - edges[i].lo < 1e-3f;
      missed += fullCounts[i] > 0 && cullCounts[i] == 0;
    }
    CHECK(unbounded == 0);
    CHECK(atEdge == edges.size());  // all at their boundary, kept by the full projection
    CHECK(missed == 0);
    CHECK(cullCounts == fullCounts);
  }
  CHECK(ctx.validationMessages() == 0);
}
