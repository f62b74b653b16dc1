#pragma once
// Instance masks in (16-bit id PNG, SAM's JSON with COCO RLE), the Set-of-Mark numbering and the composited mark map.
#include <cstdint>
#include <string>
#include <vector>

namespace splatrel {

// A mask of one image at full resolution, with its Set-of-Mark number.
struct MaskRegion {
  int mark = 0;                 // 1..255 once numbered (the source's id before)
  int sourceId = 0;             // the id in the source file (PNG value, or 1 + index in SAM JSON)
  std::vector<uint8_t> pixels;  // width x height, nonzero = inside
  size_t area = 0;
};

// Reads an image's masks: a 16-bit id PNG (each nonzero id one mask; mark = id) or SAM's automatic-mask JSON
// (a list of {"segmentation": {"size": [h, w], "counts": RLE}}, COCO compressed or uncompressed; mark = 1 + index).
// Errors name the file and the field; a size other than width x height is an error.
std::vector<MaskRegion> loadMasks(const std::string& path, int width, int height);

// The masks a Set-of-Mark picture numbers at most (SAM-style cap, largest first): som, supervise and the simulated
// teacher's default.
constexpr int kSetOfMarkMaxMasks = 40;

// The Set-of-Mark numbering: non-empty masks sorted by area, largest first (ties keep their order), at most
// `maxMasks` kept, numbered 1..m.
std::vector<MaskRegion> somNumbering(std::vector<MaskRegion> masks, int maxMasks = kSetOfMarkMaxMasks);

// One mark per pixel, larger masks first so smaller ones are drawn over them (0 = no mask).
std::vector<uint16_t> compositeMarks(const std::vector<MaskRegion>& masks, int width, int height);

// Decodes a COCO RLE (compressed string) of an h x w mask, column-major as COCO stores it, into row-major bytes.
// Throws std::runtime_error on malformed counts.
std::vector<uint8_t> decodeCocoRle(const std::string& counts, int height, int width);

}  // namespace splatrel
