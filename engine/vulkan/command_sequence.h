#pragma once
// Recorded compute dispatches with their descriptor bindings and barriers, submitted as one command buffer.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <type_traits>
#include <string>
#include <utility>
#include <vector>

#include "engine/vulkan/compute_kernel.h"
#include "engine/vulkan/gpu_buffer.h"

namespace splatrel {

// The buffers of one dispatch, each set at its named binding (the shared layout headers name them); a dispatch
// refuses one left unset, so a binding the host forgets is an error, not a stale descriptor.
class Bindings {
 public:
  explicit Bindings(const ComputeKernel& k) : kernel_(&k), buffers_(k.bindings(), nullptr) {}
  Bindings(const ComputeKernel& k, std::initializer_list<std::pair<uint32_t, const GpuBuffer*>> list) : Bindings(k) { set(list); }
  Bindings& set(uint32_t binding, const GpuBuffer& buffer);
  Bindings& set(std::initializer_list<std::pair<uint32_t, const GpuBuffer*>> list) {
    for (const auto& [binding, buffer] : list) set(binding, *buffer);
    return *this;
  }
  const ComputeKernel& kernel() const { return *kernel_; }
  const std::vector<const GpuBuffer*>& buffers() const { return buffers_; }

 private:
  const ComputeKernel* kernel_;
  std::vector<const GpuBuffer*> buffers_;
};

// A recorded list of dispatches, fills and timestamps, submitted at once and waited for.
// Every dispatch is followed by a full compute/transfer barrier: simple, and correct for chains of kernels.
class CommandSequence {
 public:
  explicit CommandSequence(VulkanContext& ctx, uint32_t maxDispatches = 512);
  ~CommandSequence();
  CommandSequence(const CommandSequence&) = delete;
  CommandSequence& operator=(const CommandSequence&) = delete;

  // Starts recording (resets descriptors and timestamps of the previous recording).
  void begin();
  // Records the bindings' kernel with its buffers, push constants of exactly its push-constant size, and groups.
  template <typename Push>
  requires(!std::is_arithmetic_v<Push>)  // a group count is not push constants
      void dispatch(const Bindings& b, const Push& push, uint32_t gx, uint32_t gy = 1, uint32_t gz = 1) {
    static_assert(std::is_trivially_copyable_v<Push>);
    if (sizeof(Push) != b.kernel().pushBytes())
      throw std::logic_error("kernel " + b.kernel().name() + " takes " + std::to_string(b.kernel().pushBytes()) +
                             " bytes of push constants, given " + std::to_string(sizeof(Push)));
    record(b, &push, gx, gy, gz);
  }
  // A kernel without push constants.
  void dispatch(const Bindings& b, uint32_t gx, uint32_t gy = 1, uint32_t gz = 1);
  // Fills `bytes` (rounded to 4) of a buffer from offset 0 with a 32-bit value.
  void fill(const GpuBuffer& b, uint32_t value, size_t bytes);
  // Records a timestamp that ends the stage named `label` (the stage began at the previous mark or begin()).
  void mark(const std::string& label);
  // Submits, waits, and collects the timestamps.
  void submit();
  // (label, milliseconds) of each stage of the last submitted recording; empty without timestamps.
  const std::vector<std::pair<std::string, double>>& stageTimes() const { return stages_; }
  // (label, bytes) of the same stages: every buffer bound to each of its dispatches counted once through (its
  // used() bytes) plus the bytes filled. What the stage moves at least if each dispatch reads or writes each of its
  // buffers once: bench's memory roofline divides it by the stage's time.
  const std::vector<std::pair<std::string, double>>& stageBytes() const { return stageBytes_; }

 private:
  void record(const Bindings& b, const void* push, uint32_t gx, uint32_t gy, uint32_t gz);
  void barrier();
  VulkanContext* ctx_;
  VkCommandBuffer cb_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
  VkQueryPool queries_ = VK_NULL_HANDLE;
  uint32_t maxQueries_ = 64;
  std::vector<std::string> labels_;
  std::vector<std::pair<std::string, double>> stages_, stageBytes_;
  std::vector<double> markBytes_;  // per label of the recording: the bytes of its dispatches and fills
  double pendingBytes_ = 0;        // since the last mark
  bool recording_ = false;
};

}  // namespace splatrel
