#pragma once
// The compiled shaders, embedded in the binary, found by name.
#include <cstddef>
#include <cstdint>
#include <string>

namespace splatrel {
// One compiled compute shader embedded in the binary.
struct SpirvBlob {
  const uint32_t* code;
  size_t bytes;
};
// Returns the embedded SPIR-V of shaders/<name>.comp; throws if there is none.
SpirvBlob findSpirv(const std::string& name);
}  // namespace splatrel
