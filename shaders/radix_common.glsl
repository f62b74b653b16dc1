// Radix sort geometry: 4-bit digits, 256 threads x 8 consecutive keys per block.
#ifndef SPLATREL_RADIX_COMMON_GLSL
#define SPLATREL_RADIX_COMMON_GLSL
#define RADIX_BINS 16u
#define RADIX_THREADS 256
#define RADIX_PER_THREAD 8u
#define RADIX_BLOCK 2048u
#endif
