#pragma once
// The SPLATREL_* environment (docs/cli.md), read here, in the CLI layer, and handed to the engine as options: the
// engine reads no environment variable.
#include <string>

#include "engine/raster/raster_options.h"
#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// SPLATREL_FWD_LAYOUT / SPLATREL_BWD_LAYOUT (tile | subgroup), SPLATREL_TILE_SIZE (16 | 8),
// SPLATREL_FWD_ROWS_PER_THREAD / SPLATREL_BWD_ROWS_PER_THREAD, SPLATREL_SUBGROUP_COLS, SPLATREL_TILE_SORT (radix),
// SPLATREL_RADIX_THREADS, SPLATREL_SLOT_LIMIT, SPLATREL_BWD_ONE_BLOCK, SPLATREL_CULL_FIRST (on | off). Throws naming the
// variable on a bad value.
RasterOptions rasterOptionsFromEnvironment();
// `device` (a --device flag; empty: SPLATREL_DEVICE), validation layers where SPLATREL_VALIDATION is set and not 0.
ContextOptions contextOptions(const std::string& device);
// The API key in environment variable `variable` (empty when unset): keys stay out of argv and shell history.
std::string apiKeyFromEnvironment(const std::string& variable);
// The key an http text encoder sends: $SPLATREL_API_KEY, else $OPENAI_API_KEY, else none.
std::string textEncoderKeyFromEnvironment();

}  // namespace splatrel
