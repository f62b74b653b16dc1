#pragma once
// Device buffers with RAII ownership, host upload and readback through staging.
#include <vulkan/vulkan.h>

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// A storage buffer in device memory. Host-visible memory is used directly where the device offers it
// (lavapipe, ReBAR GPUs); otherwise uploads and downloads go through a temporary staging buffer.
class GpuBuffer {
 public:
  GpuBuffer(VulkanContext& ctx, std::string name) : ctx_(&ctx), name_(std::move(name)) {}
  ~GpuBuffer();
  GpuBuffer(const GpuBuffer&) = delete;
  GpuBuffer& operator=(const GpuBuffer&) = delete;

  // Makes the buffer hold at least `bytes` (contents are lost when it grows). Keeps the allocation otherwise.
  void reserve(size_t bytes);
  // Copies host data into the buffer at `offset`, growing it first when needed (then from offset 0 only).
  void upload(const void* src, size_t bytes, size_t offset = 0);
  // Copies `bytes` from the buffer at `offset` to host memory.
  void download(void* dst, size_t bytes, size_t offset = 0) const;

  template <class T>
  void uploadVector(const std::vector<T>& v) {
    upload(v.data(), v.size() * sizeof(T));
  }
  template <class T>
  std::vector<T> downloadVector(size_t count, size_t offset = 0) const {
    std::vector<T> v(count);
    if (count) download(v.data(), count * sizeof(T), offset * sizeof(T));
    return v;
  }

  VkBuffer handle() const { return buffer_; }
  size_t capacity() const { return capacity_; }
  // The bytes last asked for (reserve, upload): what a kernel bound to it reads or writes at most, once through.
  size_t used() const { return used_; }
  const std::string& name() const { return name_; }
  // True when the memory is mapped and host-visible (no staging copies).
  bool hostVisible() const { return mapped_ != nullptr; }
  // A view of the whole buffer as a uniform texel buffer of `format` (made on first use, kept until it reallocates).
  VkBufferView texelView(VkFormat format) const;

 private:
  void release();
  VulkanContext* ctx_;
  std::string name_;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  void* mapped_ = nullptr;
  size_t capacity_ = 0;
  size_t used_ = 0;
  uint64_t allocBytes_ = 0;  // the memory allocation's size (>= capacity_), reported to the context
  mutable std::vector<std::pair<VkFormat, VkBufferView>> views_;
};

}  // namespace splatrel
