#pragma once
// Set-of-Mark pictures: each mask's anchor and numbered label drawn over the image, and the prompt the model is
// asked.
#include <cstdint>
#include <string>
#include <vector>

#include "engine/io/image_io.h"
#include "fields/supervision/mark_labels.h"

namespace splatrel {

// Where a mark's number is drawn: the mask's most interior pixel (largest chamfer distance to another mark,
// to no mask or to the image border) and that distance in pixels.
struct MarkAnchor {
  int mark = 0;
  int x = 0, y = 0;
  float interior = 0;
};

// One anchor per mark present in `markMap` (width x height, 0 = no mask), by increasing mark: the most interior
// pixel of the mask whose label box does not cover a label placed before (smaller masks are placed first;
// candidates stay off the outer quarter of the mask, else the most interior pixel is used).
std::vector<MarkAnchor> markAnchors(const std::vector<uint16_t>& markMap, int width, int height);

// Per pixel of a mask, the 3-4 chamfer distance (3 per pixel step) to the nearest pixel of another mark, of no
// mask or outside the image; 1 << 29 where there is no mask.
std::vector<int> markInteriorDistance(const std::vector<uint16_t>& markMap, int width, int height);

// The Set-of-Mark image: each mask tinted with its color at `alpha` (the paper's 0.15) and outlined, and its
// number in white on a dark box (placeMarkLabels). `rgb` is 3-channel.
Image drawSetOfMark(const Image& rgb, const std::vector<uint16_t>& markMap, const std::vector<MarkLabel>& labels, float alpha = 0.15f);

// The paper's two-stage prompt (object identification, then relationships and affordances), asking for JSON.
const std::string& setOfMarkPrompt();

}  // namespace splatrel
