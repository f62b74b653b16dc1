#pragma once
// Pixel pairs for the relationship loss: drawn from masks with a configured share of related pairs.
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include "fields/supervision/relationship_store.h"

namespace splatrel {

// How the pair pixel sampler draws (ray pixel, query pixel) pairs from a relationship store.
struct PairSamplerOptions {
  int imagesPerBatch = 4;         // distinct images per batch (fewer when the store has fewer)
  int pairsPerImage = 1024;       // pairs drawn in each of them
  float relatedFraction = -1.0f;  // share of pairs with a related target; < 0: as the masks fall (paper's sampler)
  float maskWeightPower = 1.0f;   // a mask is drawn with weight area^power: 1 = per pixel, 0 = every mask alike
  QueryRole role = QueryRole::Subject;
  uint32_t seed = 0;
};

// One supervised pair: full-resolution pixels of one image and the store's embedding id for them.
struct PixelPair {
  uint32_t image = 0;
  uint16_t rayX = 0, rayY = 0, queryX = 0, queryY = 0;
  uint32_t target = RelationshipStore::kNone;
};

// Draws batches of pixel pairs, both pixels inside masks of the same image; seeded and deterministic.
class PairSampler {
 public:
  PairSampler(const RelationshipStore& store, const PairSamplerOptions& options);
  // The next batch: imagesPerBatch x pairsPerImage pairs, grouped by image.
  std::vector<PixelPair> next();
  // `count` pairs of store image `image`, drawn as next() draws them but from a generator seeded by `seed`: the
  // same (image, count, seed) gives the same pairs whatever was drawn before (a fit seeds it by step). An image
  // without masks gives none.
  std::vector<PixelPair> sampleImage(uint32_t image, int count, uint64_t seed);
  // The same, with both pixels of every pair where `allowed(x, y)` (full-resolution pixels) holds: the masks keep
  // their cells with an allowed pixel (weighted by that share of their area) and a cell gives one of its allowed
  // pixels. None where no mask has one.
  std::vector<PixelPair> sampleImage(uint32_t image, int count, uint64_t seed, const std::function<bool(int, int)>& allowed);
  // Images with at least one mask (the others are never drawn).
  size_t usableImages() const { return usable_.size(); }

 private:
  struct ImageIndex {
    std::vector<int> marks;                    // marks present in the reduced map
    std::vector<double> cumulative;            // cumulative mask weights, same order
    std::vector<std::vector<uint32_t>> cells;  // reduced pixels of each mark
    std::vector<std::pair<int, int>> related;  // (subject, object) marks present in the map
  };
  int drawMark(const ImageIndex& ix, std::mt19937_64& rng);
  // `allowed`: null, or one flag per full-resolution pixel of the image (row-major).
  void pixelOf(const StoreImage& im, const ImageIndex& ix, int markSlot, uint16_t* x, uint16_t* y, std::mt19937_64& rng,
               const std::vector<uint8_t>* allowed);
  void drawPairs(uint32_t image, const ImageIndex& ix, int count, std::mt19937_64& rng, std::vector<PixelPair>& out,
                 const std::vector<uint8_t>* allowed = nullptr);
  const RelationshipStore& store_;
  PairSamplerOptions opt_;
  std::mt19937_64 rng_;
  std::vector<ImageIndex> index_;
  std::vector<uint32_t> usable_;
};

}  // namespace splatrel
