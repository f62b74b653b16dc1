#include "engine/vulkan/compute_kernel.h"

#include "engine/vulkan/spirv_table.h"

namespace splatrel {

KernelLayout& KernelLayout::texel(uint32_t binding, VkFormat format) {
  if (binding >= bindings.size())
    throw std::logic_error("kernel " + shader + ": binding " + std::to_string(binding) + " of " + std::to_string(bindings.size()));
  bindings[binding] = format;
  return *this;
}

ComputeKernel::ComputeKernel(VulkanContext& ctx, const KernelLayout& kl, const std::vector<uint32_t>& specialization)
    : ctx_(&ctx), name_(kl.shader), bindings_(uint32_t(kl.bindings.size())), pushBytes_(kl.pushBytes), texel_(kl.bindings) {
  const std::string& shader = kl.shader;
  const uint32_t bindings = bindings_, pushBytes = pushBytes_;
  SpirvBlob blob = findSpirv(shader);
  VkShaderModuleCreateInfo mi{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  mi.codeSize = blob.bytes;
  mi.pCode = blob.code;
  vkCheck(vkCreateShaderModule(ctx.device(), &mi, nullptr, &module_), ("vkCreateShaderModule " + shader).c_str());

  std::vector<VkDescriptorSetLayoutBinding> b(bindings);
  for (uint32_t i = 0; i < bindings; ++i) {
    b[i].binding = i;
    b[i].descriptorType = descriptorType(i);
    b[i].descriptorCount = 1;
    b[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo li{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  li.bindingCount = bindings;
  li.pBindings = b.data();
  vkCheck(vkCreateDescriptorSetLayout(ctx.device(), &li, nullptr, &setLayout_), "vkCreateDescriptorSetLayout");

  VkPushConstantRange pr{VK_SHADER_STAGE_COMPUTE_BIT, 0, pushBytes};
  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &setLayout_;
  pli.pushConstantRangeCount = pushBytes ? 1 : 0;
  pli.pPushConstantRanges = &pr;
  vkCheck(vkCreatePipelineLayout(ctx.device(), &pli, nullptr, &layout_), "vkCreatePipelineLayout");

  std::vector<VkSpecializationMapEntry> entries(specialization.size());
  for (size_t i = 0; i < specialization.size(); ++i) entries[i] = {uint32_t(i), uint32_t(i * 4), 4};
  VkSpecializationInfo si{uint32_t(entries.size()), entries.data(), specialization.size() * 4, specialization.data()};
  VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  ci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  ci.stage.module = module_;
  ci.stage.pName = "main";
  ci.stage.pSpecializationInfo = specialization.empty() ? nullptr : &si;
  ci.layout = layout_;
  vkCheck(vkCreateComputePipelines(ctx.device(), VK_NULL_HANDLE, 1, &ci, nullptr, &pipeline_),
          ("vkCreateComputePipelines " + shader).c_str());
}

VkDescriptorType ComputeKernel::descriptorType(uint32_t binding) const {
  return texelFormat(binding) == VK_FORMAT_UNDEFINED ? VK_DESCRIPTOR_TYPE_STORAGE_BUFFER : VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
}

ComputeKernel::~ComputeKernel() {
  VkDevice d = ctx_->device();
  vkDestroyPipeline(d, pipeline_, nullptr);
  vkDestroyPipelineLayout(d, layout_, nullptr);
  vkDestroyDescriptorSetLayout(d, setLayout_, nullptr);
  vkDestroyShaderModule(d, module_, nullptr);
}

}  // namespace splatrel
