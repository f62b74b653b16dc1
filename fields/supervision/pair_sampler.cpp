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
  return int(std::min<size_t>(ix.cumulative.size() - 1,
                              size_t(std::upper_bound(ix.cumulative.begin(), ix.cumulative.end(), u) - ix.cumulative.begin())));
}

void PairSampler::pixelOf(const StoreImage& im, const ImageIndex& ix, int slot, uint16_t* x, uint16_t* y, std::mt19937_64& rng,
                          const std::vector<uint8_t>* allowed) {
  const auto& cells = ix.cells[size_t(slot)];
  uint32_t c = cells[std::uniform_int_distribution<size_t>(0, cells.size() - 1)(rng)];
  // A random full-resolution pixel of the reduced cell (the cell's label is its supervision).
  int cx = int(c % uint32_t(im.width)), cy = int(c / uint32_t(im.width));
  int x0 = cx * im.factor, y0 = cy * im.factor;
  int w = std::min(im.factor, im.fullWidth - x0), h = std::min(im.factor, im.fullHeight - y0);
  if (allowed) {  // one of the cell's allowed pixels (the index kept only cells with one)
    int ok[256][2], n = 0;
    for (int yy = y0; yy < y0 + h; ++yy)
      for (int xx = x0; xx < x0 + w && n < 256; ++xx)
        if ((*allowed)[size_t(yy) * size_t(im.fullWidth) + size_t(xx)]) ok[n][0] = xx, ok[n][1] = yy, ++n;
    const int k = std::uniform_int_distribution<int>(0, std::max(0, n - 1))(rng);
    *x = uint16_t(n ? ok[k][0] : x0);
    *y = uint16_t(n ? ok[k][1] : y0);
    return;
  }
  *x = uint16_t(x0 + std::uniform_int_distribution<int>(0, w - 1)(rng));
  *y = uint16_t(y0 + std::uniform_int_distribution<int>(0, h - 1)(rng));
}

std::vector<PixelPair> PairSampler::next() {
  // Distinct images for the batch: a partial Fisher-Yates shuffle of the usable ones.
  const size_t nImg = std::min(usable_.size(), size_t(opt_.imagesPerBatch));
  for (size_t k = 0; k < nImg; ++k)
    std::swap(usable_[k], usable_[k + std::uniform_int_distribution<size_t>(0, usable_.size() - 1 - k)(rng_)]);
  std::vector<PixelPair> out;
  out.reserve(nImg * size_t(opt_.pairsPerImage));
  for (size_t k = 0; k < nImg; ++k) drawPairs(usable_[k], index_[usable_[k]], opt_.pairsPerImage, rng_, out);
  return out;
}

std::vector<PixelPair> PairSampler::sampleImage(uint32_t image, int count, uint64_t seed) {
  if (image >= index_.size()) throw std::out_of_range("pair sampler: image " + std::to_string(image) + " is not in the store");
  std::vector<PixelPair> out;
  if (index_[image].marks.empty() || count <= 0) return out;
  out.reserve(size_t(count));
  std::mt19937_64 rng(seed);
  drawPairs(image, index_[image], count, rng, out);
  return out;
}

std::vector<PixelPair> PairSampler::sampleImage(uint32_t image, int count, uint64_t seed, const std::function<bool(int, int)>& allowed) {
  if (image >= index_.size()) throw std::out_of_range("pair sampler: image " + std::to_string(image) + " is not in the store");
  const StoreImage& im = store_.image(image);
  const ImageIndex& full = index_[image];
  if (im.factor > 16) throw std::runtime_error("pair sampler: cells of more than 16 x 16 pixels");
  // The predicate once per pixel of the masks' cells (every drawn pixel used to ask it for its whole cell).
  std::vector<uint8_t> map(size_t(im.fullWidth) * size_t(im.fullHeight), 0);
  // The index of the allowed part: marks with an allowed cell, weighted by the kept share of their area.
  ImageIndex ix;
  std::vector<int> slotOf(full.marks.size(), -1);
  for (size_t s = 0; s < full.marks.size(); ++s) {
    std::vector<uint32_t> kept;
    for (uint32_t c : full.cells[s]) {
      const int x0 = int(c % uint32_t(im.width)) * im.factor, y0 = int(c / uint32_t(im.width)) * im.factor;
      const int x1 = std::min(x0 + im.factor, im.fullWidth), y1 = std::min(y0 + im.factor, im.fullHeight);
      bool any = false;
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x)
          if (allowed(x, y)) map[size_t(y) * size_t(im.fullWidth) + size_t(x)] = 1, any = true;
      if (any) kept.push_back(c);
    }
    if (kept.empty()) continue;
    const double area = double(im.maskArea[size_t(full.marks[s])]) * double(kept.size()) / double(full.cells[s].size());
    slotOf[s] = int(ix.marks.size());
    ix.marks.push_back(full.marks[s]);
    ix.cells.push_back(std::move(kept));
    ix.cumulative.push_back((ix.cumulative.empty() ? 0.0 : ix.cumulative.back()) + std::pow(area, double(opt_.maskWeightPower)));
  }
  for (auto [a, b] : full.related)
    if (slotOf[size_t(a)] >= 0 && slotOf[size_t(b)] >= 0) ix.related.push_back({slotOf[size_t(a)], slotOf[size_t(b)]});
  std::vector<PixelPair> out;
  if (ix.marks.empty() || count <= 0) return out;
  out.reserve(size_t(count));
  std::mt19937_64 rng(seed);
  drawPairs(image, ix, count, rng, out, &map);
  return out;
}

void PairSampler::drawPairs(uint32_t i, const ImageIndex& ix, int count, std::mt19937_64& rng, std::vector<PixelPair>& out,
                            const std::vector<uint8_t>* allowed) {
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  const StoreImage& im = store_.image(i);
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
    pixelOf(im, ix, raySlot, &p.rayX, &p.rayY, rng, allowed);
    pixelOf(im, ix, querySlot, &p.queryX, &p.queryY, rng, allowed);
    p.target = store_.lookup(i, p.rayX, p.rayY, p.queryX, p.queryY, opt_.role);
    out.push_back(p);
  }
}

}  // namespace splatrel
