#include "fields/supervision/pair_sampler.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace splatrel {

PairSampler::PairSampler(const RelationshipStore& store, const PairSamplerOptions& o) : store_(store), opt_(o), rng_(o.seed) {
  if (o.imagesPerBatch < 1 || o.pairsPerImage < 1) throw std::runtime_error("pair sampler: images and pairs per batch must be positive");
  if (o.relatedFraction > 1.0f) throw std::runtime_error("pair sampler: related fraction above 1");
  index_.resize(store.images());
  for (size_t i = 0; i < store.images(); ++i) {
    const StoreImage& im = store.image(i);
    ImageIndex& ix = index_[i];
    std::vector<int> slot(256, -1);
    for (int m = 1; m < 256; ++m)
      if (im.maskArea[m] > 0) {
        slot[m] = int(ix.marks.size());
        ix.marks.push_back(m);
      }
    ix.cells.resize(ix.marks.size());
    for (size_t p = 0; p < im.seg.size(); ++p)
      if (im.seg[p]) ix.cells[slot[im.seg[p]]].push_back(uint32_t(p));
    double acc = 0;
    for (int m : ix.marks) ix.cumulative.push_back(acc += std::pow(double(im.maskArea[m]), double(o.maskWeightPower)));
    for (uint16_t k : im.pairKeys) {
      int s = k >> 8, ob = k & 255;
      if (slot[s] >= 0 && slot[ob] >= 0) ix.related.push_back({slot[s], slot[ob]});
    }
    if (!ix.marks.empty()) usable_.push_back(uint32_t(i));
  }
  if (usable_.empty()) throw std::runtime_error("pair sampler: no image of the store has a mask");
}

int PairSampler::drawMark(const ImageIndex& ix, std::mt19937_64& rng) {
  double u = std::uniform_real_distribution<double>(0.0, ix.cumulative.back())(rng);
  return int(std::min<size_t>(ix.cumulative.size() - 1, size_t(std::upper_bound(ix.cumulative.begin(), ix.cumulative.end(), u) - ix.cumulative.begin())));
}

void PairSampler::pixelOf(const StoreImage& im, const ImageIndex& ix, int slot, uint16_t* x, uint16_t* y, std::mt19937_64& rng) {
  const auto& cells = ix.cells[size_t(slot)];
  uint32_t c = cells[std::uniform_int_distribution<size_t>(0, cells.size() - 1)(rng)];
  // A random full-resolution pixel of the reduced cell (the cell's label is its supervision).
  int cx = int(c % uint32_t(im.width)), cy = int(c / uint32_t(im.width));
  int x0 = cx * im.factor, y0 = cy * im.factor;
  int w = std::min(im.factor, im.fullWidth - x0), h = std::min(im.factor, im.fullHeight - y0);
  *x = uint16_t(x0 + std::uniform_int_distribution<int>(0, w - 1)(rng));
  *y = uint16_t(y0 + std::uniform_int_distribution<int>(0, h - 1)(rng));
}

std::vector<PixelPair> PairSampler::next() {
  // Distinct images for the batch: a partial Fisher-Yates shuffle of the usable ones.
  const size_t nImg = std::min(usable_.size(), size_t(opt_.imagesPerBatch));
  for (size_t k = 0; k < nImg; ++k) std::swap(usable_[k], usable_[k + std::uniform_int_distribution<size_t>(0, usable_.size() - 1 - k)(rng_)]);
  std::vector<PixelPair> out;
  out.reserve(nImg * size_t(opt_.pairsPerImage));
  for (size_t k = 0; k < nImg; ++k) drawPairs(usable_[k], opt_.pairsPerImage, rng_, out);
  return out;
}

std::vector<PixelPair> PairSampler::sampleImage(uint32_t image, int count, uint64_t seed) {
  if (image >= index_.size()) throw std::out_of_range("pair sampler: image " + std::to_string(image) + " is not in the store");
  std::vector<PixelPair> out;
  if (index_[image].marks.empty() || count <= 0) return out;
  out.reserve(size_t(count));
  std::mt19937_64 rng(seed);
  drawPairs(image, count, rng, out);
  return out;
}

void PairSampler::drawPairs(uint32_t i, int count, std::mt19937_64& rng, std::vector<PixelPair>& out) {
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  const StoreImage& im = store_.image(i);
  const ImageIndex& ix = index_[i];
  for (int n = 0; n < count; ++n) {
    int raySlot = 0, querySlot = 0;
    bool wantRelated = opt_.relatedFraction >= 0 && !ix.related.empty() && u01(rng) < opt_.relatedFraction;
    if (wantRelated) {
      auto [s, o] = ix.related[std::uniform_int_distribution<size_t>(0, ix.related.size() - 1)(rng)];
      querySlot = opt_.role == QueryRole::Subject ? s : o;
      raySlot = opt_.role == QueryRole::Subject ? o : s;
    } else {
      for (int tries = 0; tries < 64; ++tries) {  // natural draw, or an unrelated one when balancing
        raySlot = drawMark(ix, rng);
        querySlot = drawMark(ix, rng);
        if (opt_.relatedFraction < 0) break;
        int q = ix.marks[querySlot], r = ix.marks[raySlot];
        uint32_t id = opt_.role == QueryRole::Subject ? store_.pairId(i, q, r) : store_.pairId(i, r, q);
        if (id == RelationshipStore::kNone) break;
      }
    }
    PixelPair p;
    p.image = i;
    pixelOf(im, ix, raySlot, &p.rayX, &p.rayY, rng);
    pixelOf(im, ix, querySlot, &p.queryX, &p.queryY, rng);
    p.target = store_.lookup(i, p.rayX, p.rayY, p.queryX, p.queryY, opt_.role);
    out.push_back(p);
  }
}

}  // namespace splatrel
