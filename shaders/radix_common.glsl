// Radix sort geometry: 4- or 5-bit digits (specialization constant 1), blocks of 2048 keys, RADIX_THREADS invocations
// (specialization constant 0) of RADIX_BLOCK / RADIX_THREADS consecutive keys each. GPUs use 256 and scan each digit
// over the invocations in shared memory; CPU drivers one subgroup (8 lanes on lavapipe), whose scans are subgroup
// operations, because there each shared-memory access is a loop over the lanes (measured: docs/perf.md).
#ifndef SPLATREL_RADIX_COMMON_GLSL
#define SPLATREL_RADIX_COMMON_GLSL
layout(constant_id = 0) const uint RADIX_THREADS = 256u;
layout(constant_id = 1) const uint RADIX_BITS = 4u;  // bits per digit (pass)
layout(constant_id = 2) const bool RADIX_ONE_SUBGROUP = false;  // RADIX_THREADS is the subgroup size (CPU drivers)
const uint RADIX_BINS = 1u << RADIX_BITS;
const uint RADIX_PER_THREAD = RADIX_BLOCK / RADIX_THREADS;
#endif
