#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "engine/io/image_io.h"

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

// Glyph scale for an image: digits are 5x7 cells of scale x scale pixels (legible to a model at any size).
int markGlyphScale(int width, int height);

// The Set-of-Mark image: each mask tinted with its color at `alpha` (the paper's 0.15) and outlined, and its
// number in white on a dark box at its anchor. `rgb` is 3-channel.
Image drawSetOfMark(const Image& rgb, const std::vector<uint16_t>& markMap, const std::vector<MarkAnchor>& anchors,
                    float alpha = 0.15f);

// The bitmap of a digit string as drawn (rows of '#' and '.'), for tests that check what is on the image.
std::vector<std::string> markGlyphs(const std::string& digits);

// The paper's two-stage prompt (object identification, then relationships and affordances), asking for JSON.
const std::string& setOfMarkPrompt();

}  // namespace splatrel
