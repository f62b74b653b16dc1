#include "engine/vulkan/gpu_buffer.h"

#include <cstring>
#include <stdexcept>
#include <thread>

namespace splatrel {

namespace {
constexpr VkBufferUsageFlags kUsage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT |
                                      VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;

// memcpy on two threads above this size (a model's parameters each step; measured in docs/perf.md).
constexpr size_t kParallelCopyBytes = size_t(4) << 20;
void copyBytes(void* dst, const void* src, size_t bytes) {
  if (bytes < kParallelCopyBytes) {
    std::memcpy(dst, src, bytes);
    return;
  }
  const size_t half = bytes / 2 / 64 * 64;
  std::thread t([&] { std::memcpy(static_cast<char*>(dst) + half, static_cast<const char*>(src) + half, bytes - half); });
  std::memcpy(dst, src, half);
  t.join();
}

int findMemoryType(const VkPhysicalDeviceMemoryProperties& mp, uint32_t bits, VkMemoryPropertyFlags want) {
  for (uint32_t i = 0; i < mp.memoryTypeCount; ++i)
    if ((bits & (1u << i)) && (mp.memoryTypes[i].propertyFlags & want) == want) return int(i);
  return -1;
}

struct RawBuffer {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  void* mapped = nullptr;
  VkDeviceSize bytes = 0;  // allocation size, for the context's bookkeeping
};

// Allocates a buffer; `hostOnly` asks for host-visible memory (staging), else device-local is preferred
// and mapped when it is also host-visible.
RawBuffer allocate(VulkanContext& ctx, size_t bytes, bool hostOnly, const std::string& name) {
  RawBuffer rb;
  VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bi.size = bytes;
  bi.usage = kUsage;
  bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  vkCheck(vkCreateBuffer(ctx.device(), &bi, nullptr, &rb.buffer), "vkCreateBuffer");
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(ctx.device(), rb.buffer, &req);
  const auto& mp = ctx.memory();
  const VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  int type = -1;
  if (hostOnly) {
    type = findMemoryType(mp, req.memoryTypeBits, host | VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
    if (type < 0) type = findMemoryType(mp, req.memoryTypeBits, host);
  } else {
    type = findMemoryType(mp, req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | host);
    // Small device-local+host heaps (256 MiB BAR) are not worth exhausting for big arrays.
    if (type >= 0 && mp.memoryHeaps[mp.memoryTypes[type].heapIndex].size < (size_t(1) << 30) &&
        ctx.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU)
      type = -1;
    if (type < 0) type = findMemoryType(mp, req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    if (type < 0) type = findMemoryType(mp, req.memoryTypeBits, host);
  }
  if (type < 0) throw std::runtime_error("no memory type for buffer '" + name + "'");
  VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = uint32_t(type);
  VkResult r = vkAllocateMemory(ctx.device(), &ai, nullptr, &rb.memory);
  if (r != VK_SUCCESS) {
    vkDestroyBuffer(ctx.device(), rb.buffer, nullptr);
    throw std::runtime_error("out of device memory allocating " + std::to_string(bytes >> 20) + " MiB for '" + name + "'");
  }
  rb.bytes = req.size;
  ctx.trackAllocation(int64_t(req.size));
  vkBindBufferMemory(ctx.device(), rb.buffer, rb.memory, 0);
  if (mp.memoryTypes[type].propertyFlags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT)
    vkCheck(vkMapMemory(ctx.device(), rb.memory, 0, VK_WHOLE_SIZE, 0, &rb.mapped), "vkMapMemory");
  return rb;
}

void freeRaw(VulkanContext& ctx, RawBuffer& rb) {
  if (rb.mapped) vkUnmapMemory(ctx.device(), rb.memory);
  if (rb.buffer) vkDestroyBuffer(ctx.device(), rb.buffer, nullptr);
  if (rb.memory) {
    vkFreeMemory(ctx.device(), rb.memory, nullptr);
    ctx.trackAllocation(-int64_t(rb.bytes));
  }
  rb = {};
}
}  // namespace

GpuBuffer::~GpuBuffer() { release(); }

VkBufferView GpuBuffer::texelView(VkFormat format) const {
  for (auto& [f, v] : views_)
    if (f == format) return v;
  if (!buffer_) throw std::logic_error("buffer '" + name_ + "' has no storage for a texel view");
  VkBufferViewCreateInfo vi{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
  vi.buffer = buffer_;
  vi.format = format;
  vi.offset = 0;
  vi.range = VK_WHOLE_SIZE;
  VkBufferView view;
  vkCheck(vkCreateBufferView(ctx_->device(), &vi, nullptr, &view), ("vkCreateBufferView " + name_).c_str());
  views_.emplace_back(format, view);
  return view;
}

void GpuBuffer::release() {
  for (auto& [f, v] : views_) vkDestroyBufferView(ctx_->device(), v, nullptr);
  views_.clear();
  RawBuffer rb{buffer_, memory_, mapped_, allocBytes_};
  freeRaw(*ctx_, rb);
  allocBytes_ = 0;
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
  capacity_ = 0;
}

void GpuBuffer::reserve(size_t bytes) {
  if (bytes == 0) bytes = 4;
  used_ = bytes;
  if (bytes <= capacity_) return;
  const size_t limit = ctx_->properties().limits.maxStorageBufferRange;
  if (bytes > limit)
    throw std::runtime_error("buffer '" + name_ + "' needs " + std::to_string(bytes >> 20) +
                             " MiB, over the device's maxStorageBufferRange of " + std::to_string(limit >> 20) +
                             " MiB (lower --max-gaussians or the image size)");
  // Grow by 1.5x so per-step size changes (intersections) do not reallocate every step.
  size_t want = std::min(limit, std::max(bytes, capacity_ + capacity_ / 2));
  want = (want + 255) & ~size_t(255);
  if (want > limit) want = bytes;
  if (capacity_) vkDeviceWaitIdle(ctx_->device());
  release();
  RawBuffer rb = allocate(*ctx_, want, false, name_);
  buffer_ = rb.buffer;
  memory_ = rb.memory;
  mapped_ = rb.mapped;
  allocBytes_ = rb.bytes;
  capacity_ = want;
}

void GpuBuffer::upload(const void* src, size_t bytes, size_t offset) {
  if (bytes == 0) return;
  reserve(offset + bytes);
  if (mapped_) {
    copyBytes(static_cast<char*>(mapped_) + offset, src, bytes);
    return;
  }
  RawBuffer staging = allocate(*ctx_, bytes, true, name_ + " (staging)");
  std::memcpy(staging.mapped, src, bytes);
  ctx_->immediate([&](VkCommandBuffer cb) {
    VkBufferCopy c{0, offset, bytes};
    vkCmdCopyBuffer(cb, staging.buffer, buffer_, 1, &c);
  });
  freeRaw(*ctx_, staging);
}

void GpuBuffer::download(void* dst, size_t bytes, size_t offset) const {
  if (bytes == 0) return;
  if (offset + bytes > capacity_) throw std::runtime_error("download past the end of buffer '" + name_ + "'");
  if (mapped_) {
    copyBytes(dst, static_cast<const char*>(mapped_) + offset, bytes);
    return;
  }
  RawBuffer staging = allocate(*ctx_, bytes, true, name_ + " (staging)");
  ctx_->immediate([&](VkCommandBuffer cb) {
    VkBufferCopy c{offset, 0, bytes};
    vkCmdCopyBuffer(cb, buffer_, staging.buffer, 1, &c);
  });
  std::memcpy(dst, staging.mapped, bytes);
  freeRaw(*ctx_, staging);
}

}  // namespace splatrel
