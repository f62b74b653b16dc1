#include "engine/vulkan/command_sequence.h"

#include <algorithm>
#include <stdexcept>

namespace splatrel {

CommandSequence::CommandSequence(VulkanContext& ctx, uint32_t maxDispatches) : ctx_(&ctx) {
  VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ai.commandPool = ctx.commandPool();
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  vkCheck(vkAllocateCommandBuffers(ctx.device(), &ai, &cb_), "vkAllocateCommandBuffers");
  VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  vkCheck(vkCreateFence(ctx.device(), &fci, nullptr, &fence_), "vkCreateFence");
  VkDescriptorPoolSize ps[2] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, maxDispatches * 16},
                                {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, maxDispatches * 8}};
  VkDescriptorPoolCreateInfo pi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  pi.maxSets = maxDispatches;
  pi.poolSizeCount = 2;
  pi.pPoolSizes = ps;
  vkCheck(vkCreateDescriptorPool(ctx.device(), &pi, nullptr, &pool_), "vkCreateDescriptorPool");
  if (ctx.timestampPeriodNs() > 0) {
    VkQueryPoolCreateInfo qi{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
    qi.queryCount = maxQueries_;
    vkCheck(vkCreateQueryPool(ctx.device(), &qi, nullptr, &queries_), "vkCreateQueryPool");
  }
}

CommandSequence::~CommandSequence() {
  VkDevice d = ctx_->device();
  vkDeviceWaitIdle(d);
  if (queries_) vkDestroyQueryPool(d, queries_, nullptr);
  vkDestroyDescriptorPool(d, pool_, nullptr);
  vkDestroyFence(d, fence_, nullptr);
  vkFreeCommandBuffers(d, ctx_->commandPool(), 1, &cb_);
}

void CommandSequence::begin() {
  vkCheck(vkResetDescriptorPool(ctx_->device(), pool_, 0), "vkResetDescriptorPool");
  vkResetCommandBuffer(cb_, 0);
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(cb_, &bi);
  labels_.clear();
  markBytes_.clear();
  pendingBytes_ = 0;
  recording_ = true;
  if (queries_) {
    vkCmdResetQueryPool(cb_, queries_, 0, maxQueries_);
    vkCmdWriteTimestamp(cb_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_, 0);
  }
}

void CommandSequence::barrier() {
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT |
                     VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cb_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0,
                       nullptr, 0, nullptr);
}

Bindings& Bindings::set(uint32_t binding, const GpuBuffer& buffer) {
  if (binding >= buffers_.size())
    throw std::logic_error("kernel " + kernel_->name() + " has " + std::to_string(buffers_.size()) + " bindings, not " +
                           std::to_string(binding + 1));
  if (buffers_[binding]) throw std::logic_error("kernel " + kernel_->name() + ": binding " + std::to_string(binding) + " set twice");
  buffers_[binding] = &buffer;
  return *this;
}

void CommandSequence::dispatch(const Bindings& b, uint32_t gx, uint32_t gy, uint32_t gz) {
  if (b.kernel().pushBytes() != 0)
    throw std::logic_error("kernel " + b.kernel().name() + " takes " + std::to_string(b.kernel().pushBytes()) + " bytes of push constants");
  record(b, nullptr, gx, gy, gz);
}

void CommandSequence::record(const Bindings& bindings, const void* push, uint32_t gx, uint32_t gy, uint32_t gz) {
  if (!recording_) throw std::logic_error("CommandSequence::dispatch outside begin/submit");
  const ComputeKernel& k = bindings.kernel();
  const std::vector<const GpuBuffer*>& buffers = bindings.buffers();
  for (size_t i = 0; i < buffers.size(); ++i)
    if (!buffers[i]) throw std::logic_error("kernel " + k.name() + ": binding " + std::to_string(i) + " not set");
  if (gx == 0 || gy == 0 || gz == 0) return;
  VkDescriptorSetLayout layout = k.setLayout();
  VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  ai.descriptorPool = pool_;
  ai.descriptorSetCount = 1;
  ai.pSetLayouts = &layout;
  VkDescriptorSet set;
  vkCheck(vkAllocateDescriptorSets(ctx_->device(), &ai, &set), "vkAllocateDescriptorSets (too many dispatches in one sequence)");
  std::vector<VkDescriptorBufferInfo> infos;
  infos.reserve(buffers.size());
  for (const GpuBuffer* b : buffers) {
    if (!b->handle()) throw std::logic_error("kernel " + k.name() + ": buffer '" + b->name() + "' was never allocated");
    infos.push_back({b->handle(), 0, VK_WHOLE_SIZE});
  }
  std::vector<VkWriteDescriptorSet> writes(buffers.size());
  std::vector<VkBufferView> views(buffers.size());
  size_t i = 0;
  for (const GpuBuffer* b : buffers) {
    writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    writes[i].dstSet = set;
    writes[i].dstBinding = uint32_t(i);
    writes[i].descriptorCount = 1;
    writes[i].descriptorType = k.descriptorType(uint32_t(i));
    if (writes[i].descriptorType == VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER) {
      views[i] = b->texelView(k.texelFormat(uint32_t(i)));
      writes[i].pTexelBufferView = &views[i];
    } else {
      writes[i].pBufferInfo = &infos[i];
    }
    ++i;
  }
  vkUpdateDescriptorSets(ctx_->device(), uint32_t(writes.size()), writes.data(), 0, nullptr);
  vkCmdBindPipeline(cb_, VK_PIPELINE_BIND_POINT_COMPUTE, k.pipeline());
  vkCmdBindDescriptorSets(cb_, VK_PIPELINE_BIND_POINT_COMPUTE, k.layout(), 0, 1, &set, 0, nullptr);
  if (k.pushBytes()) vkCmdPushConstants(cb_, k.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, k.pushBytes(), push);
  vkCmdDispatch(cb_, gx, gy, gz);
  barrier();
  // Each buffer once, however many bindings it fills.
  for (size_t j = 0; j < buffers.size(); ++j)
    if (std::find(buffers.begin(), buffers.begin() + j, buffers[j]) == buffers.begin() + j) pendingBytes_ += double(buffers[j]->used());
}

void CommandSequence::fill(const GpuBuffer& b, uint32_t value, size_t bytes) {
  bytes = (bytes + 3) & ~size_t(3);
  if (bytes == 0) return;
  vkCmdFillBuffer(cb_, b.handle(), 0, bytes, value);
  barrier();
  pendingBytes_ += double(bytes);
}

void CommandSequence::mark(const std::string& label) {
  if (!queries_ || labels_.size() + 1 >= maxQueries_) return;
  labels_.push_back(label);
  markBytes_.push_back(pendingBytes_);
  pendingBytes_ = 0;
  vkCmdWriteTimestamp(cb_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_, uint32_t(labels_.size()));
}

void CommandSequence::submit() {
  vkEndCommandBuffer(cb_);
  recording_ = false;
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cb_;
  vkCheck(vkQueueSubmit(ctx_->queue(), 1, &si, fence_), "vkQueueSubmit");
  vkCheck(vkWaitForFences(ctx_->device(), 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
  vkResetFences(ctx_->device(), 1, &fence_);
  stages_.clear();
  stageBytes_.clear();
  for (size_t i = 0; i < labels_.size(); ++i) stageBytes_.push_back({labels_[i], markBytes_[i]});
  if (queries_ && !labels_.empty()) {
    std::vector<uint64_t> ts(labels_.size() + 1);
    vkCheck(vkGetQueryPoolResults(ctx_->device(), queries_, 0, uint32_t(ts.size()), ts.size() * 8, ts.data(), 8,
                                  VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT),
            "vkGetQueryPoolResults");
    for (size_t i = 0; i < labels_.size(); ++i)
      stages_.push_back({labels_[i], double(ts[i + 1] - ts[i]) * ctx_->timestampPeriodNs() * 1e-6});
  }
}

}  // namespace splatrel
