#pragma once
// The Vulkan instance, device and queue (a GPU, else lavapipe), validation layers, timestamp queries, memory
// bookkeeping.
#include <vulkan/vulkan.h>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace splatrel {

// Throws std::runtime_error naming the call when a Vulkan result is not VK_SUCCESS.
void vkCheck(VkResult r, const char* what);

// Options for choosing and opening a device.
struct ContextOptions {
  std::string device;       // "" = first GPU, else the CPU driver; a number = index; text = name substring
  bool validation = false;  // enable VK_LAYER_KHRONOS_validation (the CLI sets it from SPLATREL_VALIDATION)
};

// Instance, physical + logical device, one compute queue, and a command pool: the one Vulkan "manager".
class VulkanContext {
 public:
  explicit VulkanContext(const ContextOptions& opt = {});
  ~VulkanContext();
  VulkanContext(const VulkanContext&) = delete;
  VulkanContext& operator=(const VulkanContext&) = delete;

  VkDevice device() const { return device_; }
  VkPhysicalDevice physical() const { return physical_; }
  VkQueue queue() const { return queue_; }
  uint32_t queueFamily() const { return queueFamily_; }
  VkCommandPool commandPool() const { return pool_; }
  const VkPhysicalDeviceProperties& properties() const { return props_; }
  const VkPhysicalDeviceMemoryProperties& memory() const { return memProps_; }
  uint32_t subgroupSize() const { return subgroupSize_; }
  std::string deviceName() const { return props_.deviceName; }
  // Nanoseconds per timestamp tick; 0 when the queue has no timestamps.
  double timestampPeriodNs() const { return timestampPeriod_; }
  // Number of validation messages (warnings and errors) reported since creation.
  uint64_t validationMessages() const { return validationCount_.load(); }
  bool validationEnabled() const { return validation_; }
  // Lists the devices the loader sees, one "index: name (type)" per entry.
  static std::vector<std::string> listDevices();

  // Runs `record` in a one-shot command buffer and waits for it (uploads, staging copies).
  template <class F>
  void immediate(F&& record) {
    VkCommandBuffer cb = beginImmediate();
    record(cb);
    endImmediate(cb);
  }

  void onValidationMessage(const char* msg);
  // Device memory bookkeeping (GpuBuffer reports each allocation and free): bytes held now and the high-water mark.
  void trackAllocation(int64_t deltaBytes);
  uint64_t allocatedBytes() const { return uint64_t(allocated_.load()); }
  uint64_t peakAllocatedBytes() const { return uint64_t(peak_.load()); }
  // Restarts the high-water mark at what is held now.
  void resetPeakAllocation() { peak_ = allocated_.load(); }

 private:
  VkCommandBuffer beginImmediate();
  void endImmediate(VkCommandBuffer cb);

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queueFamily_ = 0;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkFence immediateFence_ = VK_NULL_HANDLE;
  VkPhysicalDeviceProperties props_{};
  VkPhysicalDeviceMemoryProperties memProps_{};
  uint32_t subgroupSize_ = 0;
  double timestampPeriod_ = 0;
  bool validation_ = false;
  std::atomic<uint64_t> validationCount_{0};
  std::atomic<int64_t> allocated_{0}, peak_{0};
  std::mutex logMutex_;
};

}  // namespace splatrel
