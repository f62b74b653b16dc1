// Radix sort geometry: 4- or 5-bit digits (specialization constant 1), blocks of 2048 keys, RADIX_THREADS invocations (specialization constant 0, at
// least 16) of RADIX_BLOCK / RADIX_THREADS consecutive keys each. GPUs use 256; CPU drivers 16, because the
// scatter scans each digit serially over the invocations in shared memory, which dominated on lavapipe: 256 x 8
// took 2.4x, 64 x 32 1.3x the time of 16 x 128 (docs/perf.md).
#ifndef SPLATREL_RADIX_COMMON_GLSL
#define SPLATREL_RADIX_COMMON_GLSL
#define RADIX_BLOCK 2048u
layout(constant_id = 0) const uint RADIX_THREADS = 256u;
layout(constant_id = 1) const uint RADIX_BITS = 4u;  // bits per digit (pass)
const uint RADIX_BINS = 1u << RADIX_BITS;
const uint RADIX_PER_THREAD = RADIX_BLOCK / RADIX_THREADS;
#endif
