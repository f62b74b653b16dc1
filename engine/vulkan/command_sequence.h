#pragma once
#include <vulkan/vulkan.h>

#include <cstdint>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

#include "engine/vulkan/compute_kernel.h"
#include "engine/vulkan/gpu_buffer.h"

namespace splatrel {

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
  // Records kernel with buffers bound in order, push constants `push` (kernel.pushBytes() bytes), groups.
  void dispatch(const ComputeKernel& k, std::initializer_list<const GpuBuffer*> buffers, const void* push,
                uint32_t gx, uint32_t gy = 1, uint32_t gz = 1);
  // Fills `bytes` (rounded to 4) of a buffer from offset 0 with a 32-bit value.
  void fill(const GpuBuffer& b, uint32_t value, size_t bytes);
  // Records a timestamp that ends the stage named `label` (the stage began at the previous mark or begin()).
  void mark(const std::string& label);
  // Submits, waits, and collects the timestamps.
  void submit();
  // (label, milliseconds) of each stage of the last submitted recording; empty without timestamps.
  const std::vector<std::pair<std::string, double>>& stageTimes() const { return stages_; }

 private:
  void barrier();
  VulkanContext* ctx_;
  VkCommandBuffer cb_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
  VkQueryPool queries_ = VK_NULL_HANDLE;
  uint32_t maxQueries_ = 64;
  std::vector<std::string> labels_;
  std::vector<std::pair<std::string, double>> stages_;
  bool recording_ = false;
};

}  // namespace splatrel
