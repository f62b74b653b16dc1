#pragma once
// The device's sorts and scans of uint32 keys, recorded into a caller's CommandSequence: an exclusive scan, and a
// stable LSD radix sort (radix_count + scan + radix_scatter per pass, docs/architecture.md). The rasterizer sorts
// Gaussians by depth and intersections by tile with them; they know nothing of splats.
#include <cstdint>
#include <memory>

#include "engine/vulkan/command_sequence.h"
#include "engine/vulkan/compute_kernel.h"
#include "engine/vulkan/gpu_buffer.h"

namespace splatrel {

// out[i] = sum of in[j] for j < i, for i in 0..n (n + 1 values: the last is the total). With `gather`, in[gather[i]].
// Up to kSmall values in one workgroup; more in up to kMaxParts workgroups over contiguous parts (the sums of the
// parts, their scan, then each part from its offset: three dispatches), so a CPU driver runs them on all its threads.
class GpuScan {
 public:
  static constexpr uint32_t kSmall = 16384, kMaxParts = 64;
  explicit GpuScan(VulkanContext& ctx);
  // The scans of one sequence share the parts' buffers: each is done before the next starts (a barrier per dispatch).
  void record(CommandSequence& seq, const GpuBuffer& in, const GpuBuffer* gather, GpuBuffer& out, uint32_t n) const;
  // The exclusive scan of in[i] != 0 as 1 or 0: each nonzero element's rank among them (out[n]: how many).
  void recordFlags(CommandSequence& seq, const GpuBuffer& in, GpuBuffer& out, uint32_t n) const;
  // The exclusive scan of the set bits of each in[i] (mask words): each word's first rank among the set bits.
  void recordBitCounts(CommandSequence& seq, const GpuBuffer& in, GpuBuffer& out, uint32_t n) const;

 private:
  void recordMode(CommandSequence& seq, const GpuBuffer& in, const GpuBuffer* gather, uint32_t source, GpuBuffer& out, uint32_t n) const;
  std::unique_ptr<ComputeKernel> kernel_;
  GpuBuffer noGather_;  // bound where there is no gather (and as the unused parts' buffers)
  GpuBuffer partials_, partOffsets_;
};

class GpuRadixSort {
 public:
  // `threads`: invocations per block of gpu::RADIX_BLOCK keys, a power of two up to 256 (GPUs 256 with shared-memory
  // scans; CPU drivers the subgroup size, with subgroup scans).
  GpuRadixSort(VulkanContext& ctx, const GpuScan& scan, uint32_t threads);
  // Digit width of a sort of keys in 0..top: 4 or 5 bits, whichever needs fewer passes (a 5-bit pass costs more).
  static uint32_t digitBits(uint32_t keyBits);
  static uint32_t passes(uint32_t keyBits, uint32_t digit);
  // Sizes the work buffers for sorts of up to `keys` keys. Call before recording: a buffer that grows after a
  // recorded dispatch uses it would leave that dispatch on the freed one.
  void reserve(size_t keys);
  // Records a stable sort of `n` keys by min(key - base, top), with the permutation (each key's original index) as
  // values (valsA is not read), or with `givenValues` the values in valsA moved with their keys. keysB and valsB
  // must hold n values. Returns true when the result is in the B buffers (an odd pass count).
  bool record(CommandSequence& seq, GpuBuffer& keysA, GpuBuffer& valsA, GpuBuffer& keysB, GpuBuffer& valsB, uint32_t n, uint32_t base,
              uint32_t top, bool givenValues = false);
  uint32_t threads() const { return threads_; }
  size_t workBytes() const;

 private:
  const GpuScan* scan_;
  uint32_t threads_;
  std::unique_ptr<ComputeKernel> count_[2], scatter_[2];  // 4- and 5-bit digits
  GpuBuffer blockHist_, blockOffsets_, threadOffsets_;
};

}  // namespace splatrel
