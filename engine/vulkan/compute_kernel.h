#pragma once
// One compute pipeline per shader (SPIR-V from spirv_table), its layout and specialization constants.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// What a kernel takes: its shader (embedded SPIR-V), one entry per binding of set 0 (in binding order, named in the
// shared layout headers): VK_FORMAT_UNDEFINED for a storage buffer, else the texel format of a uniform texel buffer;
// and the bytes of its push-constant block.
struct KernelLayout {
  std::string shader;
  std::vector<VkFormat> bindings;
  uint32_t pushBytes = 0;
  // A layout of `count` storage-buffer bindings; texel() then makes one a uniform texel buffer.
  KernelLayout(std::string shaderName, uint32_t count, uint32_t push)
      : shader(std::move(shaderName)), bindings(count, VK_FORMAT_UNDEFINED), pushBytes(push) {}
  KernelLayout& texel(uint32_t binding, VkFormat format);
  KernelLayout& texels(std::initializer_list<std::pair<uint32_t, VkFormat>> list) {
    for (const auto& [binding, format] : list) texel(binding, format);
    return *this;
  }
};

// One compute pipeline built from a KernelLayout and uint32 specialization constants with ids 0..k-1.
class ComputeKernel {
 public:
  ComputeKernel(VulkanContext& ctx, const KernelLayout& layout, const std::vector<uint32_t>& specialization = {});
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
