#include "engine/vulkan/vulkan_context.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace splatrel {

void vkCheck(VkResult r, const char* what) {
  if (r != VK_SUCCESS) throw std::runtime_error(std::string("Vulkan: ") + what + " failed (VkResult " + std::to_string(r) + ")");
}

namespace {
VKAPI_ATTR VkBool32 VKAPI_CALL debugCallback(VkDebugUtilsMessageSeverityFlagBitsEXT, VkDebugUtilsMessageTypeFlagsEXT,
                                             const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  static_cast<VulkanContext*>(user)->onValidationMessage(data->pMessage);
  return VK_FALSE;
}

bool hasLayer(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  for (auto& l : layers)
    if (std::strcmp(l.layerName, name) == 0) return true;
  return false;
}

const char* typeName(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return "CPU";
    default:
      return "other";
  }
}

VkInstance makeInstance(bool validation, std::vector<const char*>* exts) {
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "splatrel";
  app.apiVersion = VK_API_VERSION_1_2;
  VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ci.pApplicationInfo = &app;
  const char* layer = "VK_LAYER_KHRONOS_validation";
  if (validation) {
    ci.enabledLayerCount = 1;
    ci.ppEnabledLayerNames = &layer;
    exts->push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  ci.enabledExtensionCount = uint32_t(exts->size());
  ci.ppEnabledExtensionNames = exts->data();
  VkInstance inst = VK_NULL_HANDLE;
  vkCheck(vkCreateInstance(&ci, nullptr, &inst), "vkCreateInstance (is a Vulkan driver installed? try mesa-vulkan-drivers)");
  return inst;
}
}  // namespace

std::vector<std::string> VulkanContext::listDevices() {
  std::vector<const char*> exts;
  VkInstance inst = makeInstance(false, &exts);
  uint32_t n = 0;
  vkEnumeratePhysicalDevices(inst, &n, nullptr);
  std::vector<VkPhysicalDevice> devs(n);
  vkEnumeratePhysicalDevices(inst, &n, devs.data());
  std::vector<std::string> out;
  for (uint32_t i = 0; i < n; ++i) {
    VkPhysicalDeviceProperties p;
    vkGetPhysicalDeviceProperties(devs[i], &p);
    out.push_back(std::to_string(i) + ": " + p.deviceName + " (" + typeName(p.deviceType) + ")");
  }
  vkDestroyInstance(inst, nullptr);
  return out;
}

void VulkanContext::onValidationMessage(const char* msg) {
  validationCount_++;
  std::lock_guard<std::mutex> lock(logMutex_);
  std::fprintf(stderr, "[vulkan validation] %s\n", msg);
}

VulkanContext::VulkanContext(const ContextOptions& opt) {
  validation_ = opt.validation;
  if (validation_ && !hasLayer("VK_LAYER_KHRONOS_validation")) {
    std::fprintf(stderr, "warning: validation requested but VK_LAYER_KHRONOS_validation is not installed (vulkan-validationlayers)\n");
    validation_ = false;
  }
  std::vector<const char*> exts;
  instance_ = makeInstance(validation_, &exts);
  if (validation_) {
    VkDebugUtilsMessengerCreateInfoEXT mi{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
    mi.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    mi.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                     VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    mi.pfnUserCallback = debugCallback;
    mi.pUserData = this;
    auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
    if (create) vkCheck(create(instance_, &mi, nullptr, &messenger_), "vkCreateDebugUtilsMessengerEXT");
  }

  uint32_t n = 0;
  vkEnumeratePhysicalDevices(instance_, &n, nullptr);
  if (n == 0) throw std::runtime_error("no Vulkan device found (install mesa-vulkan-drivers for the CPU driver lavapipe)");
  std::vector<VkPhysicalDevice> devs(n);
  vkEnumeratePhysicalDevices(instance_, &n, devs.data());
  int chosen = -1;
  std::string want = opt.device;
  if (!want.empty()) {
    bool numeric = want.find_first_not_of("0123456789") == std::string::npos;
    for (uint32_t i = 0; i < n && chosen < 0; ++i) {
      VkPhysicalDeviceProperties p;
      vkGetPhysicalDeviceProperties(devs[i], &p);
      if ((numeric && std::stoul(want) == i) || (!numeric && std::string(p.deviceName).find(want) != std::string::npos)) chosen = int(i);
    }
    if (chosen < 0) {
      std::string list;
      for (auto& s : listDevices()) list += "\n  " + s;
      throw std::runtime_error("--device '" + want + "' matches no Vulkan device; devices:" + list);
    }
  } else {
    for (uint32_t i = 0; i < n && chosen < 0; ++i) {  // first GPU
      VkPhysicalDeviceProperties p;
      vkGetPhysicalDeviceProperties(devs[i], &p);
      if (p.deviceType == VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU || p.deviceType == VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU) chosen = int(i);
    }
    if (chosen < 0) chosen = 0;  // else the CPU driver (lavapipe)
  }
  physical_ = devs[chosen];
  vkGetPhysicalDeviceProperties(physical_, &props_);
  vkGetPhysicalDeviceMemoryProperties(physical_, &memProps_);
  if (props_.apiVersion < VK_API_VERSION_1_1) throw std::runtime_error(std::string("device ") + props_.deviceName + " lacks Vulkan 1.1");

  VkPhysicalDeviceSubgroupProperties sg{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  p2.pNext = &sg;
  vkGetPhysicalDeviceProperties2(physical_, &p2);
  subgroupSize_ = sg.subgroupSize;
  if (!(sg.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) || !(sg.supportedOperations & VK_SUBGROUP_FEATURE_ARITHMETIC_BIT))
    throw std::runtime_error(std::string("device ") + props_.deviceName + " lacks subgroup arithmetic in compute shaders");

  uint32_t qn = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &qn, nullptr);
  std::vector<VkQueueFamilyProperties> qf(qn);
  vkGetPhysicalDeviceQueueFamilyProperties(physical_, &qn, qf.data());
  int family = -1;
  for (uint32_t i = 0; i < qn && family < 0; ++i)
    if (qf[i].queueFlags & VK_QUEUE_COMPUTE_BIT) family = int(i);
  if (family < 0) throw std::runtime_error("device has no compute queue");
  queueFamily_ = uint32_t(family);
  timestampPeriod_ = qf[family].timestampValidBits ? props_.limits.timestampPeriod : 0.0;

  float prio = 1.0f;
  VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qci.queueFamilyIndex = queueFamily_;
  qci.queueCount = 1;
  qci.pQueuePriorities = &prio;
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qci;
  vkCheck(vkCreateDevice(physical_, &dci, nullptr, &device_), "vkCreateDevice");
  vkGetDeviceQueue(device_, queueFamily_, 0, &queue_);

  VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pci.queueFamilyIndex = queueFamily_;
  vkCheck(vkCreateCommandPool(device_, &pci, nullptr, &pool_), "vkCreateCommandPool");
  VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  vkCheck(vkCreateFence(device_, &fci, nullptr, &immediateFence_), "vkCreateFence");
}

VulkanContext::~VulkanContext() {
  if (device_) {
    vkDeviceWaitIdle(device_);
    vkDestroyFence(device_, immediateFence_, nullptr);
    vkDestroyCommandPool(device_, pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (messenger_) {
    auto destroy =
        reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy) destroy(instance_, messenger_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
}

VkCommandBuffer VulkanContext::beginImmediate() {
  VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ai.commandPool = pool_;
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  VkCommandBuffer cb;
  vkCheck(vkAllocateCommandBuffers(device_, &ai, &cb), "vkAllocateCommandBuffers");
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(cb, &bi);
  return cb;
}

void VulkanContext::endImmediate(VkCommandBuffer cb) {
  vkEndCommandBuffer(cb);
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cb;
  vkCheck(vkQueueSubmit(queue_, 1, &si, immediateFence_), "vkQueueSubmit");
  vkCheck(vkWaitForFences(device_, 1, &immediateFence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
  vkResetFences(device_, 1, &immediateFence_);
  vkFreeCommandBuffers(device_, pool_, 1, &cb);
}

void VulkanContext::trackAllocation(int64_t delta) {
  int64_t now = allocated_.fetch_add(delta) + delta;
  int64_t prev = peak_.load();
  while (now > prev && !peak_.compare_exchange_weak(prev, now)) {}
}

}  // namespace splatrel
