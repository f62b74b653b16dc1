#pragma once
// The numbers of a Set-of-Mark image: drawn with a real font (DejaVu Sans Bold through OpenImageIO's FreeType text
// rendering) in boxes placed so that no two overlap and each sits inside its own mask where it fits.
#include <cstdint>
#include <string>
#include <vector>

#include "engine/io/image_io.h"

namespace splatrel {

// Debian's fonts-dejavu-core; a missing file is an error naming it and the package.
const std::string& markFontPath();

// The label size for an image: a nominal font height in pixels (legible to a multi-modal model at any size).
int markFontPixels(int width, int height);

struct MarkLabel {
  int mark = 0;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // the box, [x0, x1) x [y0, y1)
  int fontPixels = 0;
  bool insideMask = false;  // every pixel of the box is the mark's
};

// One box per mark of `markMap` (0 = no mask), by increasing mark. Smaller masks are placed first (they have the
// fewest places). Each takes the most interior position where its box lies wholly inside its mask and covers no box
// placed before; where none is free the font shrinks (to 75%, then 9 pixels); a mask too small for
// any box gets one centred on its most interior free pixel (insideMask false). Boxes never overlap.
std::vector<MarkLabel> placeMarkLabels(const std::vector<uint16_t>& markMap, int width, int height);

// Draws each label: a dark box with its number in white, centred. `img` is 3-channel.
void drawMarkLabels(Image& img, const std::vector<MarkLabel>& labels);

}  // namespace splatrel
