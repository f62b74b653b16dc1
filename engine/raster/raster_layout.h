// Struct layouts and constants shared by the C++ host code and the GLSL rasterizer kernels (std430).
// Included from GLSL (shaders/*.comp) and from C++; keep every member 16-byte aligned.
#ifndef SPLATREL_RASTER_LAYOUT_H
#define SPLATREL_RASTER_LAYOUT_H

#ifdef __cplusplus
#include <cstdint>
#include <glm/glm.hpp>
namespace splatrel::gpu {
using mat4 = glm::mat4;
using vec4 = glm::vec4;
using uvec4 = glm::uvec4;
using uint = uint32_t;
#define SR_CONST constexpr
#else
#define SR_CONST const
#endif

// Tiles of the tile kernels (GPUs) are 16x16 pixels: one workgroup of 256 invocations per tile. The subgroup kernels
// (CPU drivers) bin into 8x8 tiles, one subgroup's block each (splat_rasterizer.cpp says why); the binning tile size of
// a render is RasterCamera::counts.w while it rasterizes.
SR_CONST uint TILE_SIZE = 16;
SR_CONST uint SMALL_TILE_SIZE = 8;
// Tile ids (the padding id included) up to this many are sorted by one counting-sort pass (count_tile_keys.comp)
// instead of the radix sort; each counting invocation keeps this many counters. Keys per counting invocation: the
// exclusive scan then covers bins x keys / 8192 entries.
SR_CONST uint COUNTING_SORT_BINS = 1024;
SR_CONST uint COUNTING_SORT_BLOCK = 8192;
// 3DGS constants (graphdeco): near plane, low-pass added to the 2D covariance, alpha clamp and cut-offs.
SR_CONST float NEAR_PLANE = 0.2;
SR_CONST float LOW_PASS = 0.3;
SR_CONST float ALPHA_MAX = 0.99;
SR_CONST float ALPHA_MIN = 1.0 / 255.0;
SR_CONST float T_MIN = 1e-4;
// Projection Jacobian clamp: 1.3 x tan(fov/2), which bounds the error of the affine approximation.
SR_CONST float FOV_CLAMP = 1.3;
// Radius of the splat footprint in standard deviations.
SR_CONST float SIGMA_RADIUS = 3.0;
// SH coefficient slots stored per Gaussian: degree 3 = 16 per color channel.
SR_CONST uint SH_SLOTS = 16;
// Per-Gaussian screen-space gradient record: mean2d (2), conic (3), opacity (1), rgb (3), depth (1), then C features.
SR_CONST uint GRAD2D_BASE = 10;
// Floats per gradient record in the slot and grad2d buffers: GRAD2D_BASE + C rounded up to whole vec4s, so the
// kernels move records as vec4 (fewer, aligned accesses; on lavapipe this measured the same as scalar ones).
// (A macro in GLSL: with a function defined in this header, glslang 12 + lavapipe rendered SH colors wrongly.)
#ifdef __cplusplus
constexpr inline uint gradStride(uint C) { return (GRAD2D_BASE + C + 3u) / 4u * 4u; }
#else
#define gradStride(C) ((GRAD2D_BASE + (C) + 3u) / 4u * 4u)
#endif

// One camera for one render (world -> camera in OpenCV convention: x right, y down, z forward), passed as push
// constants: 128 bytes, the limit of lavapipe and most GPUs (the kernels compute the camera center from viewmat).
// llvmpipe loads a storage buffer's members in a loop over the lanes (from one, the view matrix took half of
// ProjectFwd), and with a uniform-buffer descriptor lavapipe 22.3 leaked ~1 MB per training step.
struct RasterCamera {
  mat4 viewmat;     // world -> camera, column-major
  vec4 intrinsics;  // fx, fy, cx, cy in pixels; pixel (i, j) has its center at (i + 0.5, j + 0.5)
  vec4 background;  // rgb added with the final transmittance
  uvec4 dims;       // width, height, tiles_x, tiles_y
  uvec4 counts;     // gaussians, sh degree, feature channels C, w: see SplatRasterizer::forward (tile sizes)
};

// A projected Gaussian.
struct Splat2D {
  vec4 xy_depth_opacity;  // mean2d x, y (pixels), view depth z, activated opacity
  vec4 conic_radius;      // inverse 2D covariance (A, B, C) with power = -0.5(A dx^2 + C dy^2) - B dx dy; support half-width x
  vec4 rgb;               // view-dependent color (SH + 0.5, clamped at 0); support half-height y
};

// Small per-dispatch arguments (push constants).
struct KernelArgs {
  uint n;
  uint a;
  uint b;
  uint c;
};

// Push constants of a radix sort pass. Keys are sorted as min(key - base, top): depth keys span a narrow range of
// float bits (lego: 24 of 32), so rebasing them saves passes; keys past the visible ones (culled) clamp to top.
struct RadixArgs {
  uint n;
  uint shift;
  uint nblocks;
  uint identity;  // 1: the values are the key indices (the first pass)
  uint base;
  uint top;
  uint pad0;
  uint pad1;
};

#ifdef __cplusplus
}  // namespace splatrel::gpu
#endif
#undef SR_CONST
#endif
