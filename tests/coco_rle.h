#pragma once
// COCO's compressed RLE (pycocotools rleToString), the inverse of decodeCocoRle: input for the round-trip tests and
// the fuzz seeds.
#include <cstdint>
#include <string>
#include <vector>

namespace splatrel::test {

// The counts string of alternating run lengths (0s first), each a delta against the one two before from the third on.
inline std::string cocoCountsString(const std::vector<long>& counts) {
  std::string s;
  for (size_t i = 0; i < counts.size(); ++i) {
    long x = counts[i];
    if (i > 2) x -= counts[i - 2];
    bool more = true;
    while (more) {
      long c = x & 0x1f;
      x >>= 5;
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      s += char(c + 48);
    }
  }
  return s;
}

// A row-major mask (nonzero: inside) as COCO's column-major compressed RLE string.
inline std::string encodeCocoRle(const std::vector<uint8_t>& rowMajor, int h, int w) {
  std::vector<long> counts;
  uint8_t cur = 0;
  long run = 0;
  for (int x = 0; x < w; ++x)
    for (int y = 0; y < h; ++y) {
      const uint8_t v = rowMajor[size_t(y) * size_t(w) + size_t(x)] ? 1 : 0;
      if (v != cur) counts.push_back(run), run = 0, cur = v;
      ++run;
    }
  counts.push_back(run);
  return cocoCountsString(counts);
}

}  // namespace splatrel::test
