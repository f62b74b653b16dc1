#pragma once
// One Vulkan context shared by the tests of a process (device creation is slow on lavapipe).
#include "engine/vulkan/vulkan_context.h"

namespace splatrel::test {
inline VulkanContext& gpu() {
  static VulkanContext ctx(ContextOptions{"", true});
  return ctx;
}
}  // namespace splatrel::test
