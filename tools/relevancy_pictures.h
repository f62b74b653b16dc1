#pragma once
// Pictures of relevancy shared by `query` and `serve`: the viridis heat map over a gray render and the instances
// ranked by their mean relevancy.
#include <glm/glm.hpp>

#include <cstdint>
#include <set>
#include <vector>

#include "engine/io/image_io.h"
#include "fields/field_query.h"

namespace splatrel {

// Viridis (a perceptually uniform colormap) as a polynomial fit, t in [0, 1].
glm::vec3 viridis(float t);

// The render in gray, with the relevancy above the threshold in viridis (threshold -> 1 mapped to 0 -> 1) and the
// click (markX, markY) as a red cross (outside the image: none).
Image heatOverlay(const FieldView& v, const std::vector<float>& rho, float threshold, int markX, int markY);

// A segmentation picture: the render with the answer's pixels (answer > 0.5) tinted red, the object's (others >
// 0.5) green and the rest dimmed.
Image tintedAnswer(const Image& render, const std::vector<float>& answer, const std::vector<float>& others);

// render | heat | ground truth side by side (4 px apart): the third panel shows `answers`' instances green, the
// clicked one red and the rest in dim gray (instanceMap: the view's object ids).
Image answerComparison(const FieldView& v, const Image& heat, const std::vector<uint16_t>& instanceMap, const std::set<int>& answers,
                       int clicked);

// Instances by mean relevancy over their pixels, highest first (ties: the higher id first).
struct RankedInstance {
  double mean;
  int id;
  size_t pixels;
};
std::vector<RankedInstance> rankInstances(const std::vector<float>& rho, const std::vector<uint16_t>& instanceMap);

}  // namespace splatrel
