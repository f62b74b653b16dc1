#pragma once
// Every rasterizer kernel described once: its shader, the descriptor type of each named binding (raster_layout.h)
// and its push constants. Read-only inputs of the kernels that run heavy on CPU drivers are uniform texel buffers
// (docs/architecture.md, "What a load costs on llvmpipe"); outputs are storage buffers.
#include "engine/vulkan/compute_kernel.h"

namespace splatrel::raster_kernels {

KernelLayout projectFwd();
KernelLayout cullCandidates();
KernelLayout expandCandidates();
KernelLayout radixCount();
KernelLayout radixScatter();
KernelLayout scanExclusive();
KernelLayout compactVisible();
KernelLayout emitIntersections();
KernelLayout countTileKeys();
KernelLayout scatterTileKeys();
KernelLayout tileRangesFromOffsets();
KernelLayout tileRanges();
// The tile kernels (GPUs) read storage buffers; the subgroup kernels (CPU drivers) texel buffers, the features as
// vec4 texels where `vec4Features` (C a multiple of 4), else one float per texel.
KernelLayout rasterizeFwd();
KernelLayout rasterizeFwdSubgroup(bool vec4Features);
KernelLayout rasterizeBwd();
KernelLayout rasterizeBwdSubgroup(bool vec4Features);
KernelLayout accumulateGrads();
KernelLayout projectBwd();
KernelLayout fmaPeak();
KernelLayout streamCopy();

}  // namespace splatrel::raster_kernels
