#pragma once
#include <vulkan/vulkan.h>

#include <cstdint>
#include <string>
#include <vector>

#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// One compute pipeline built from embedded SPIR-V: `bindings` buffers at set 0, bindings 0..n-1 (storage buffers,
// or uniform texel buffers where texelFormats[i] names a format), an optional push-constant block, and uint32
// specialization constants with ids 0..k-1.
class ComputeKernel {
 public:

  ComputeKernel(VulkanContext& ctx, const std::string& shader, uint32_t bindings, uint32_t pushBytes,
                const std::vector<uint32_t>& specialization = {}, const std::vector<VkFormat>& texelFormats = {});
  ~ComputeKernel();
  ComputeKernel(const ComputeKernel&) = delete;
  ComputeKernel& operator=(const ComputeKernel&) = delete;

  VkPipeline pipeline() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSetLayout setLayout() const { return setLayout_; }
  uint32_t bindings() const { return bindings_; }
  uint32_t pushBytes() const { return pushBytes_; }
  // VK_FORMAT_UNDEFINED for a storage buffer binding, else the texel format of a uniform texel buffer binding.
  VkFormat texelFormat(uint32_t binding) const { return binding < texel_.size() ? texel_[binding] : VK_FORMAT_UNDEFINED; }
  // The descriptor type of a binding (from texelFormat).
  VkDescriptorType descriptorType(uint32_t binding) const;
  const std::string& name() const { return name_; }

 private:
  VulkanContext* ctx_;
  std::string name_;
  uint32_t bindings_;
  uint32_t pushBytes_;
  std::vector<VkFormat> texel_;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout setLayout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
};

}  // namespace splatrel
