#include "engine/raster/gpu_sort.h"

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "engine/raster/raster_kernels.h"
#include "engine/raster/raster_layout.h"

namespace splatrel {

namespace {
uint32_t groups(size_t n, uint32_t per) { return uint32_t((n + per - 1) / per); }
}  // namespace

GpuScan::GpuScan(VulkanContext& ctx)
    : kernel_(std::make_unique<ComputeKernel>(ctx, raster_kernels::scanExclusive())),
      noGather_(ctx, "scan_no_gather"),
      partials_(ctx, "scan_partials"),
      partOffsets_(ctx, "scan_part_offsets") {
  noGather_.reserve(16);
  partials_.reserve(kMaxParts * 4);
  partOffsets_.reserve((kMaxParts + 1) * 4);
}

void GpuScan::record(CommandSequence& seq, const GpuBuffer& in, const GpuBuffer* gather, GpuBuffer& out, uint32_t n) const {
  recordMode(seq, in, gather, gather ? gpu::SCAN_GATHER_INPUT : gpu::SCAN_PLAIN, out, n);
}

void GpuScan::recordFlags(CommandSequence& seq, const GpuBuffer& in, GpuBuffer& out, uint32_t n) const {
  recordMode(seq, in, nullptr, gpu::SCAN_FLAGS, out, n);
}

void GpuScan::recordBitCounts(CommandSequence& seq, const GpuBuffer& in, GpuBuffer& out, uint32_t n) const {
  recordMode(seq, in, nullptr, gpu::SCAN_BIT_COUNT, out, n);
}

void GpuScan::recordMode(CommandSequence& seq, const GpuBuffer& in, const GpuBuffer* gather, uint32_t source, GpuBuffer& out,
                         uint32_t n) const {
  const GpuBuffer& idx = gather ? *gather : noGather_;
  auto pass = [&](const GpuBuffer& input, const GpuBuffer& indices, const GpuBuffer& offsets, const GpuBuffer& output,
                  const GpuBuffer& partials, const gpu::ScanArgs& a, uint32_t groups) {
    seq.dispatch(Bindings(*kernel_, {{gpu::SCAN_IN, &input},
                                     {gpu::SCAN_GATHER, &indices},
                                     {gpu::SCAN_PART_OFFSETS, &offsets},
                                     {gpu::SCAN_OUT, &output},
                                     {gpu::SCAN_PARTIALS, &partials}}),
                 a, groups);
  };
  if (n <= kSmall) {
    pass(in, idx, noGather_, out, noGather_, gpu::ScanArgs{n, source, 1, gpu::SCAN_WHOLE}, 1);
    return;
  }
  const uint32_t parts = std::min(kMaxParts, (n + kSmall - 1) / kSmall);
  pass(in, idx, noGather_, noGather_, partials_, gpu::ScanArgs{n, source, parts, gpu::SCAN_REDUCE}, parts);
  pass(partials_, noGather_, noGather_, partOffsets_, noGather_, gpu::ScanArgs{parts, gpu::SCAN_PLAIN, 1, gpu::SCAN_WHOLE}, 1);
  pass(in, idx, partOffsets_, out, noGather_, gpu::ScanArgs{n, source, parts, gpu::SCAN_DOWNSWEEP}, parts);
}

GpuRadixSort::GpuRadixSort(VulkanContext& ctx, const GpuScan& scan, uint32_t threads)
    : scan_(&scan),
      threads_(threads),
      blockHist_(ctx, "radix_hist"),
      blockOffsets_(ctx, "radix_offsets"),
      threadOffsets_(ctx, "radix_thread_offsets") {
  if (threads < 1 || threads > 256 || (threads & (threads - 1)) != 0)
    throw std::invalid_argument("radix sort: " + std::to_string(threads) + " invocations per block (a power of two up to 256)");
  const uint32_t oneSubgroup = threads == ctx.subgroupSize() ? 1u : 0u;  // subgroup scans instead of shared memory
  for (uint32_t d : {4u, 5u}) {
    count_[d - 4] = std::make_unique<ComputeKernel>(ctx, raster_kernels::radixCount(), std::vector<uint32_t>{threads, d, oneSubgroup});
    scatter_[d - 4] = std::make_unique<ComputeKernel>(ctx, raster_kernels::radixScatter(), std::vector<uint32_t>{threads, d, oneSubgroup});
  }
}

uint32_t GpuRadixSort::passes(uint32_t keyBits, uint32_t digit) { return std::max(1u, (keyBits + digit - 1) / digit); }
uint32_t GpuRadixSort::digitBits(uint32_t keyBits) { return passes(keyBits, 5) < passes(keyBits, 4) ? 5u : 4u; }

void GpuRadixSort::reserve(size_t keys) {
  const size_t blocks = std::max<size_t>(1, groups(keys, gpu::RADIX_BLOCK)), bins = 32;  // the 5-bit digits' bins
  blockHist_.reserve(bins * blocks * 4);
  blockOffsets_.reserve((bins * blocks + 1) * 4);
  threadOffsets_.reserve(bins * blocks * threads_ * 4);
}

bool GpuRadixSort::record(CommandSequence& seq, GpuBuffer& keysA, GpuBuffer& valsA, GpuBuffer& keysB, GpuBuffer& valsB, uint32_t n,
                          uint32_t base, uint32_t top, bool givenValues) {
  const uint32_t bits = std::max(1u, uint32_t(32 - __builtin_clz(std::max(1u, top))));  // bits of 0..top
  const uint32_t digit = digitBits(bits);
  const uint32_t passCount = passes(bits, digit);  // at least one: it writes the permutation
  const uint32_t bins = 1u << digit;
  const uint32_t nblocks = std::max(1u, groups(n, gpu::RADIX_BLOCK));
  if (blockHist_.capacity() < size_t(bins) * nblocks * 4 || threadOffsets_.capacity() < size_t(bins) * nblocks * threads_ * 4)
    throw std::logic_error("radix sort of " + std::to_string(n) + " keys recorded without reserve()");
  GpuBuffer *kin = &keysA, *vin = &valsA, *kout = &keysB, *vout = &valsB;
  for (uint32_t p = 0; p < passCount; ++p) {
    const gpu::RadixArgs a{n, digit * p, nblocks, p == 0 && !givenValues ? 1u : 0u, base, top, 0, 0};
    seq.dispatch(Bindings(*count_[digit - 4], {{gpu::RADIX_COUNT_KEYS, kin},
                                               {gpu::RADIX_COUNT_BLOCK_HIST, &blockHist_},
                                               {gpu::RADIX_COUNT_THREAD_OFFSETS, &threadOffsets_}}),
                 a, nblocks);
    scan_->record(seq, blockHist_, nullptr, blockOffsets_, bins * nblocks);
    // vals_in is not read in the first pass (identity) unless the values are given.
    seq.dispatch(Bindings(*scatter_[digit - 4], {{gpu::RADIX_SCATTER_KEYS_IN, kin},
                                                 {gpu::RADIX_SCATTER_VALS_IN, vin},
                                                 {gpu::RADIX_SCATTER_BLOCK_OFFSETS, &blockOffsets_},
                                                 {gpu::RADIX_SCATTER_THREAD_OFFSETS, &threadOffsets_},
                                                 {gpu::RADIX_SCATTER_KEYS_OUT, kout},
                                                 {gpu::RADIX_SCATTER_VALS_OUT, vout}}),
                 a, nblocks);
    std::swap(kin, kout);
    std::swap(vin, vout);
  }
  return passCount % 2 == 1;
}

size_t GpuRadixSort::workBytes() const { return blockHist_.capacity() + blockOffsets_.capacity() + threadOffsets_.capacity(); }

}  // namespace splatrel
