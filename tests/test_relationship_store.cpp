// The compact relationship store against a dense per-pixel-pair reference, its file round trip and size at the
// paper's scale, and the pair sampler's statistics.
#include <catch2/catch.hpp>

#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <unistd.h>

#include "fields/supervision/pair_sampler.h"
#include "fields/supervision/relationship_store.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kVocab = {"standing on", "lying on",     "hanging on", "attached to", "part of",  "same as",
                                         "bigger than", "smaller than", "close by",   "inside",      "turns on", "above"};

struct RandomImage {
  int w, h;
  std::vector<MaskRegion> masks;
  std::vector<MarkRelation> relations;
};

// Overlapping random ellipses and rectangles, and random relations (some repeated pairs, some unknown marks).
RandomImage randomImage(std::mt19937& rng, int w, int h, int nMasks, int nRel) {
  RandomImage r{w, h, {}, {}};
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int m = 1; m <= nMasks; ++m) {
    MaskRegion k;
    k.mark = m;
    k.pixels.assign(size_t(w) * h, 0);
    float cx = u(rng) * w, cy = u(rng) * h, rx = 2 + u(rng) * w * 0.4f, ry = 2 + u(rng) * h * 0.4f;
    bool ellipse = u(rng) < 0.5f;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        float dx = (x + 0.5f - cx) / rx, dy = (y + 0.5f - cy) / ry;
        if (ellipse ? dx * dx + dy * dy < 1 : std::abs(dx) < 1 && std::abs(dy) < 1) k.pixels[size_t(y) * w + x] = 1;
      }
    r.masks.push_back(k);
  }
  for (int i = 0; i < nRel; ++i) {
    MarkRelation rel;
    rel.subject = 1 + int(rng() % (nMasks + 1));  // nMasks + 1 is unknown: ignored
    rel.object = 1 + int(rng() % nMasks);
    int np = 1 + int(rng() % 3);
    for (int k = 0; k < np; ++k) rel.predicates.push_back(kVocab[rng() % kVocab.size()]);
    r.relations.push_back(rel);
  }
  return r;
}

// Reference: the smallest mask covering the centre of the pixel's block (ties: the higher mark), then the mean of
// the predicates' unit vectors over every relation entry of the (subject, object) pair.
struct DenseReference {
  const RandomImage& img;
  int factor;
  TextEncoder& enc;
  int markAt(int x, int y) const {
    int cx = std::min(img.w - 1, (x / factor) * factor + factor / 2), cy = std::min(img.h - 1, (y / factor) * factor + factor / 2);
    int best = 0;
    size_t bestArea = SIZE_MAX;
    for (const auto& m : img.masks) {
      if (!m.pixels[size_t(cy) * img.w + cx]) continue;
      size_t a = size_t(std::count(m.pixels.begin(), m.pixels.end(), 1));
      if (a < bestArea || (a == bestArea && m.mark > best)) best = m.mark, bestArea = a;
    }
    return best;
  }
  // Empty = unlabeled.
  std::vector<float> target(int rx, int ry, int qx, int qy, QueryRole role) const {
    int r = markAt(rx, ry), q = markAt(qx, qy);
    if (!r || !q) return {};
    int s = role == QueryRole::Subject ? q : r, o = role == QueryRole::Subject ? r : q;
    std::set<std::string> preds;
    for (const auto& rel : img.relations)
      if (rel.subject == s && rel.object == o && s != o && s <= int(img.masks.size()))
        preds.insert(rel.predicates.begin(), rel.predicates.end());
    if (preds.empty()) return enc.encode({"none"})[0];
    std::vector<double> mean(size_t(enc.dim()), 0.0);
    for (const auto& p : preds) {
      auto v = enc.encode({p})[0];
      for (size_t k = 0; k < v.size(); ++k) mean[k] += v[k];
    }
    double n = 0;
    for (double x : mean) n += x * x;
    std::vector<float> out(mean.size());
    for (size_t k = 0; k < mean.size(); ++k) out[k] = float(mean[k] / std::sqrt(n));
    return out;
  }
};

}  // namespace

TEST_CASE("relationship store: lookups equal a dense per-pixel-pair reference, file round trip", "[store]") {
  std::mt19937 rng(99);
  HashTextEncoder enc;
  RelationshipStoreBuilder b(enc, 4);
  std::vector<RandomImage> imgs;
  for (int i = 0; i < 6; ++i) imgs.push_back(randomImage(rng, 50 + 7 * i, 38 + 3 * i, 8 + i, 25));  // sizes not multiples of 4
  for (auto& im : imgs) b.addImage(im.w, im.h, im.masks, im.relations);
  CHECK(b.ignoredRelations() > 0);
  RelationshipStore s = b.finish();
  REQUIRE(s.images() == imgs.size());
  CHECK(s.phrase(0) == "none");
  size_t checked = 0, unlabeled = 0, related = 0;
  for (size_t i = 0; i < imgs.size(); ++i) {
    DenseReference ref{imgs[i], 4, enc};
    for (int t = 0; t < 1500; ++t) {
      int rx = int(rng() % imgs[i].w), ry = int(rng() % imgs[i].h), qx = int(rng() % imgs[i].w), qy = int(rng() % imgs[i].h);
      for (QueryRole role : {QueryRole::Subject, QueryRole::Object}) {
        auto want = ref.target(rx, ry, qx, qy, role);
        uint32_t id = s.lookup(i, rx, ry, qx, qy, role);
        if (want.empty()) {
          CHECK(id == RelationshipStore::kUnlabeled);
          ++unlabeled;
          continue;
        }
        REQUIRE(id < s.embeddings());
        related += id != RelationshipStore::kNone;
        auto got = s.embedding(id);
        float maxDiff = 0;
        for (size_t k = 0; k < got.size(); ++k) maxDiff = std::max(maxDiff, std::abs(got[k] - want[k]));
        CHECK(maxDiff < 2e-3f);  // FP16
        ++checked;
      }
    }
  }
  CHECK(checked > 5000);
  CHECK(unlabeled > 100);
  CHECK(related > 200);
  // Predicate sets are deduplicated: fewer rows than related pairs.
  size_t pairs = 0;
  for (size_t i = 0; i < s.images(); ++i) pairs += s.image(i).pairKeys.size();
  CHECK(s.embeddings() < pairs);

  fs::path f = fs::temp_directory_path() / ("splatrel_store_" + std::to_string(::getpid()) + ".bin");
  s.save(f.string());
  RelationshipStore l = RelationshipStore::load(f.string());
  CHECK(l.bytes() == s.bytes());
  CHECK(fs::file_size(f) == s.bytes());
  CHECK(l.encoderId() == "hash-v2-512");
  for (int t = 0; t < 2000; ++t) {
    size_t i = rng() % imgs.size();
    int rx = int(rng() % imgs[i].w), ry = int(rng() % imgs[i].h), qx = int(rng() % imgs[i].w), qy = int(rng() % imgs[i].h);
    CHECK(l.lookup(i, rx, ry, qx, qy, QueryRole::Subject) == s.lookup(i, rx, ry, qx, qy, QueryRole::Subject));
  }
  CHECK(l.embedding(3) == s.embedding(3));
  fs::resize_file(f, fs::file_size(f) - 10);
  CHECK_THROWS_WITH(RelationshipStore::load(f.string()), Catch::Contains(f.string()) && Catch::Contains("truncated"));
  fs::remove(f);
  CHECK_THROWS_WITH(RelationshipStore::load(f.string()), Catch::Contains("cannot open"));
}

TEST_CASE("relationship store: size for 200 views at 640x480 with 40 masks each", "[store]") {
  std::mt19937 rng(5);
  HashTextEncoder enc;
  RelationshipStoreBuilder b(enc, 4);
  const int W = 640, H = 480, views = 200, masks = 40;
  size_t relations = 0;
  for (int v = 0; v < views; ++v) {
    std::vector<uint16_t> map(size_t(W) * H, 0);
    for (int m = masks; m >= 1; --m) {  // nested-ish rectangles: later (smaller marks) over earlier
      int w = 20 + int(rng() % 300), h = 20 + int(rng() % 220), x0 = int(rng() % (W - w)), y0 = int(rng() % (H - h));
      for (int y = y0; y < y0 + h; ++y)
        for (int x = x0; x < x0 + w; ++x) map[size_t(y) * W + x] = uint16_t(m);
    }
    std::vector<MarkRelation> rel;
    for (int k = 0; k < 80; ++k) {  // a talkative LLM: 80 related pairs of 40 marks, 1-3 predicates each
      MarkRelation r{1 + int(rng() % masks), 1 + int(rng() % masks), {}};
      for (int p = 0, n = 1 + int(rng() % 3); p < n; ++p) r.predicates.push_back(kVocab[rng() % kVocab.size()]);
      rel.push_back(r);
    }
    relations += rel.size();
    b.addImage(W, H, map, rel);
  }
  RelationshipStore s = b.finish();
  const double mb = double(s.bytes()) / 1e6;
  // The dense alternative the paper cites: n * m * (m - 1) * w * h * d values in FP16.
  const double denseTb = double(views) * masks * (masks - 1) * W * H * 512 * 2 / 1e12;
  WARN("relationship store, " << views << " views 640x480, " << masks << " masks, " << relations << " relations: " << mb << " MB ("
                              << s.embeddings() << " distinct predicate sets x 512 FP16); dense maps would be " << denseTb << " TB");
  CHECK(mb <= 50.0);
  CHECK(s.images() == size_t(views));
}

TEST_CASE("pair sampler: related fraction and per-mask frequencies match the configuration", "[store]") {
  std::mt19937 rng(21);
  HashTextEncoder enc(32);
  RelationshipStoreBuilder b(enc, 4);
  std::vector<RandomImage> imgs;
  for (int i = 0; i < 5; ++i) {
    imgs.push_back(randomImage(rng, 96, 72, 10, 12));
    b.addImage(96, 72, imgs.back().masks, imgs.back().relations);
  }
  RelationshipStore s = b.finish();

  SECTION("balanced: the configured share of related pairs, every pixel inside a mask") {
    for (float f : {0.3f, 0.5f}) {
      PairSamplerOptions o;
      o.relatedFraction = f;
      o.imagesPerBatch = 3;
      o.pairsPerImage = 512;
      o.seed = 4;
      PairSampler ps(s, o);
      size_t rel = 0, n = 0;
      for (int it = 0; it < 40; ++it) {
        auto batch = ps.next();
        REQUIRE(batch.size() == 3 * 512u);
        std::set<uint32_t> images;
        for (const auto& p : batch) {
          images.insert(p.image);
          CHECK(p.target != RelationshipStore::kUnlabeled);
          CHECK(p.target == s.lookup(p.image, p.rayX, p.rayY, p.queryX, p.queryY, QueryRole::Subject));
          rel += p.target != RelationshipStore::kNone;
          ++n;
        }
        CHECK(images.size() == 3);
      }
      CHECK(double(rel) / double(n) == Approx(f).margin(0.02));
    }
  }
  SECTION("natural: ray masks drawn by area^power") {
    for (float power : {0.0f, 1.0f}) {
      PairSamplerOptions o;
      o.relatedFraction = -1;
      o.maskWeightPower = power;
      o.imagesPerBatch = 1;
      o.pairsPerImage = 4000;
      o.seed = 9;
      PairSampler ps(s, o);
      std::map<uint32_t, std::map<int, size_t>> counts;
      std::map<uint32_t, size_t> totals;
      for (int it = 0; it < 25; ++it)
        for (const auto& p : ps.next()) {
          counts[p.image][s.image(p.image).markAt(p.rayX, p.rayY)]++;
          totals[p.image]++;
        }
      for (const auto& [i, byMark] : counts) {
        const StoreImage& im = s.image(i);
        double sum = 0;
        for (int m = 1; m < 256; ++m) sum += im.maskArea[m] ? std::pow(double(im.maskArea[m]), power) : 0.0;
        for (int m = 1; m < 256; ++m) {
          if (!im.maskArea[m]) continue;
          double want = std::pow(double(im.maskArea[m]), power) / sum;
          double got = byMark.count(m) ? double(byMark.at(m)) / double(totals[i]) : 0.0;
          INFO("image " << i << " mark " << m << " power " << power);
          CHECK(got == Approx(want).margin(0.02));
        }
      }
    }
  }
  SECTION("restricted to allowed pixels: every pixel allowed, the related share kept, masks by their allowed area") {
    // The fit's regions: the left half of 16-pixel columns (a pattern that cuts the cells of factor 4 nowhere) and
    // one that cuts them (x % 6 < 3), where a cell gives only its allowed pixels.
    for (int pattern = 0; pattern < 2; ++pattern) {
      auto allowed = [&](int x, int y) { return pattern == 0 ? (x / 16) % 2 == 0 && y < 60 : x % 6 < 3; };
      PairSamplerOptions o;
      o.relatedFraction = 0.5f;
      o.seed = 3;
      PairSampler ps(s, o);
      for (uint32_t i = 0; i < s.images(); ++i) {
        INFO("pattern " << pattern << ", image " << i);
        auto pairs = ps.sampleImage(i, 6000, 77 + i, allowed);
        REQUIRE(pairs.size() == 6000u);
        size_t rel = 0;
        std::map<int, size_t> rays;
        for (const auto& p : pairs) {
          CHECK(allowed(p.rayX, p.rayY));
          CHECK(allowed(p.queryX, p.queryY));
          CHECK(s.image(i).markAt(p.rayX, p.rayY) != 0);
          CHECK(p.target == s.lookup(p.image, p.rayX, p.rayY, p.queryX, p.queryY, QueryRole::Subject));
          rel += p.target != RelationshipStore::kNone;
        }
        CHECK(double(rel) / 6000.0 == Approx(0.5).margin(0.03));
        // Same seed, same pairs.
        auto again = ps.sampleImage(i, 6000, 77 + i, allowed);
        CHECK(std::memcmp(pairs.data(), again.data(), pairs.size() * sizeof(PixelPair)) == 0);
      }
    }
    // With a mark-free allowed set nothing is drawn.
    PairSampler ps(s, PairSamplerOptions{});
    CHECK(ps.sampleImage(0, 100, 1, [](int, int) { return false; }).empty());
    // Natural draws inside the allowed set follow each mask's allowed area.
    PairSamplerOptions o;
    o.relatedFraction = -1;
    PairSampler nat(s, o);
    auto allowed = [](int x, int) { return x < 48; };
    const StoreImage& im = s.image(1);
    std::map<int, double> area;
    double sum = 0;
    for (int y = 0; y < im.fullHeight; ++y)
      for (int x = 0; x < 48; ++x)
        if (int m = im.markAt(x, y)) area[m] += 1, sum += 1;
    std::map<int, size_t> got;
    auto pairs = nat.sampleImage(1, 20000, 5, allowed);
    for (const auto& p : pairs) got[im.markAt(p.rayX, p.rayY)]++;
    for (const auto& [m, a] : area) {
      INFO("mark " << m);
      CHECK(double(got[m]) / double(pairs.size()) == Approx(a / sum).margin(0.02));
    }
  }
  SECTION("seeded: same seed same pairs, another seed other pairs") {
    PairSamplerOptions o;
    o.pairsPerImage = 64;
    PairSampler a(s, o), c(s, o);
    o.seed = 1;
    PairSampler d(s, o);
    auto x = a.next(), y = c.next(), z = d.next();
    CHECK(std::memcmp(x.data(), y.data(), x.size() * sizeof(PixelPair)) == 0);
    CHECK(std::memcmp(x.data(), z.data(), x.size() * sizeof(PixelPair)) != 0);
  }
}
