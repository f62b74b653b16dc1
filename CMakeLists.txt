cmake_minimum_required(VERSION 3.22)
project(splatrel VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Reproducibility: no -ffast-math, no FMA contraction differences between host builds.
set(CMAKE_CXX_FLAGS_RELEASE "-O2")
add_compile_options(-Wall -Wextra -Wno-unused-parameter -ffp-contract=off)
# AddressSanitizer + UndefinedBehaviorSanitizer over everything (the fuzzers need it; a sanitizer build runs the
# fast tests and the fuzz replay: tests/fuzz/README.md).
option(SPLATREL_SANITIZE "Build with -fsanitize=address,undefined" OFF)
option(SPLATREL_FUZZ "Build the libFuzzer binary splatrel_fuzz (needs clang; everything built with ASan + UBSan)" OFF)
if(SPLATREL_SANITIZE OR SPLATREL_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")  # GCC's "undefined" leaves out float-to-int overflow (clang's has it)
    add_compile_options(-fsanitize=float-cast-overflow)
  endif()
endif()
if(SPLATREL_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
# Precompiled headers: Eigen, nlohmann::json and Catch2 take 2-5 s to parse in every file that includes them, most
# of a clean build (docs/perf.md, "CI"). OFF builds every file from its own includes.
option(SPLATREL_PCH "Precompile the common headers (std, nlohmann::json, glm, Eigen, Catch2)" ON)
set(SPLATREL_PCH_STD <algorithm> <array> <cmath> <cstdint> <cstring> <filesystem> <fstream> <functional> <map> <memory>
    <random> <set> <sstream> <stdexcept> <string> <vector>)
# The host decoders of the fields (Eigen) run 4-5x faster with the build machine's vector units (AVX2/FMA:
# docs/perf.md). The device results already depend on the machine (lavapipe compiles the kernels for the CPU it
# runs on); scalar code stays uncontracted. OFF for a binary that must run on older x86-64 CPUs.
option(SPLATREL_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
include(CheckCXXCompilerFlag)
if(SPLATREL_NATIVE)
  check_cxx_compiler_flag(-march=native SPLATREL_HAS_MARCH_NATIVE)
  if(SPLATREL_HAS_MARCH_NATIVE)
    # AVX-512 Eigen measured no faster than AVX2 here (docs/perf.md) and trips GCC 12 warnings in its intrinsics.
    add_compile_options(-march=native -mno-avx512f)
  endif()
endif()

find_package(Vulkan REQUIRED COMPONENTS glslangValidator)
find_package(Threads REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(glm REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(CURL REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# OpenImageIO's exported include dirs name /usr/include/opencv4, absent without libopencv-dev.
foreach(prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
  get_target_property(dirs OpenImageIO::OpenImageIO ${prop})
  if(dirs)
    list(FILTER dirs EXCLUDE REGEX "opencv4")
    set_target_properties(OpenImageIO::OpenImageIO PROPERTIES ${prop} "${dirs}")
  endif()
endforeach()

# ---- shaders: GLSL -> SPIR-V -> C arrays embedded in the binary --------------------------------
file(GLOB SHADER_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/shaders/*.comp)
file(GLOB SHADER_INCLUDES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/shaders/*.glsl ${CMAKE_SOURCE_DIR}/engine/*/*_layout.h)
set(SPV_DIR ${CMAKE_BINARY_DIR}/spirv)
file(MAKE_DIRECTORY ${SPV_DIR})
set(SPV_HEADERS)
set(SPV_TABLE "")
set(SPV_INCLUDES "")
foreach(src ${SHADER_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  set(out ${SPV_DIR}/${name}.spv.h)
  # The subgroup kernels broadcast from a dynamically uniform lane (SPIR-V 1.5); they run only where Vulkan 1.2 is.
  set(env vulkan1.1)
  if(name MATCHES "_subgroup$")
    set(env vulkan1.2)
  endif()
  add_custom_command(OUTPUT ${out}
    COMMAND Vulkan::glslangValidator -V --target-env ${env} -I${CMAKE_SOURCE_DIR}/shaders
            -I${CMAKE_SOURCE_DIR}/engine/raster -I${CMAKE_SOURCE_DIR}/engine/scene --vn spv_${name} -o ${out} ${src} > /dev/null
    DEPENDS ${src} ${SHADER_INCLUDES}
    COMMENT "SPIR-V ${name}")
  list(APPEND SPV_HEADERS ${out})
  string(APPEND SPV_INCLUDES "#include \"${name}.spv.h\"\n")
  string(APPEND SPV_TABLE "  {\"${name}\", spv_${name}, sizeof(spv_${name})},\n")
endforeach()
configure_file(${CMAKE_SOURCE_DIR}/engine/vulkan/spirv_table.cpp.in ${CMAKE_BINARY_DIR}/spirv_table.cpp @ONLY)

# ---- engine library: Vulkan, the splat rasterizer, training, datasets, glTF (nothing of relationships) ----------
file(GLOB_RECURSE ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/engine/*.cpp)
add_library(splatrel_engine STATIC ${ENGINE_SOURCES} ${CMAKE_BINARY_DIR}/spirv_table.cpp ${SPV_HEADERS})
# The host loss and Adam run every step over every pixel / parameter: let GCC vectorize them (-O2 mostly does not).
set_source_files_properties(engine/optim/adam.cpp engine/optim/image_loss.cpp PROPERTIES COMPILE_OPTIONS "-O3;-fno-math-errno")
# Vulkan structs are set up as `VkFooInfo info{VK_STRUCTURE_TYPE_FOO}` with the rest zero: what -Wextra calls missing
# initializers is the idiom.
file(GLOB VULKAN_SOURCES ${CMAKE_SOURCE_DIR}/engine/vulkan/*.cpp)
set_source_files_properties(${VULKAN_SOURCES} PROPERTIES COMPILE_OPTIONS "-Wno-missing-field-initializers")
target_include_directories(splatrel_engine PUBLIC ${CMAKE_SOURCE_DIR} PRIVATE ${SPV_DIR})
target_link_libraries(splatrel_engine PUBLIC Vulkan::Vulkan OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json glm::glm Threads::Threads TinyGLTF::TinyGLTF CURL::libcurl)
if(SPLATREL_PCH)
  target_precompile_headers(splatrel_engine PRIVATE ${SPLATREL_PCH_STD} <nlohmann/json.hpp> <glm/glm.hpp>)
  # Compiled with other optimization flags than the header was.
  set_source_files_properties(engine/optim/adam.cpp engine/optim/image_loss.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
endif()

# ---- fields library: 2D supervision, scene ground truth and teacher, the feature fields; links the engine ------
file(GLOB_RECURSE FIELDS_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/fields/*.cpp)
add_library(splatrel_fields STATIC ${FIELDS_SOURCES})
target_link_libraries(splatrel_fields PUBLIC splatrel_engine Eigen3::Eigen)
# Eigen: single-threaded products (deterministic); no OpenMP.
target_compile_definitions(splatrel_fields PUBLIC EIGEN_DONT_PARALLELIZE)
if(SPLATREL_PCH)
  target_precompile_headers(splatrel_fields PRIVATE ${SPLATREL_PCH_STD} <nlohmann/json.hpp> <glm/glm.hpp> <Eigen/Dense>)
endif()

# ---- CLI -----------------------------------------------------------------------------------------
# The viewer's page (tools/viewer/) compiled into the binary.
file(GLOB VIEWER_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/viewer/*)
set(VIEWER_NAMES)
foreach(f ${VIEWER_FILES})
  get_filename_component(n ${f} NAME)
  list(APPEND VIEWER_NAMES ${n})
endforeach()
string(REPLACE ";" "|" VIEWER_FILE_ARG "${VIEWER_FILES}")
string(REPLACE ";" "|" VIEWER_NAME_ARG "${VIEWER_NAMES}")
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/viewer_files.cpp
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_BINARY_DIR}/viewer_files.cpp -DFILES=${VIEWER_FILE_ARG} -DNAMES=${VIEWER_NAME_ARG}
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${VIEWER_FILES} ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "viewer page" VERBATIM)
add_custom_target(splatrel_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_BINARY_DIR}/version.cpp -DVERSION=${PROJECT_VERSION}
          -P ${CMAKE_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/version.cpp COMMENT "version and commit" VERBATIM)
# The commands (tools/*.cpp but the entry point) as a library the CLI and the tests link, compiled once.
file(GLOB TOOLS_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cpp)
list(REMOVE_ITEM TOOLS_SOURCES ${CMAKE_SOURCE_DIR}/tools/splatrel.cpp)
add_library(splatrel_tools STATIC ${TOOLS_SOURCES} ${CMAKE_BINARY_DIR}/viewer_files.cpp)
target_link_libraries(splatrel_tools PUBLIC splatrel_fields)
add_executable(splatrel tools/splatrel.cpp ${CMAKE_BINARY_DIR}/version.cpp)
target_link_libraries(splatrel PRIVATE splatrel_tools)
add_dependencies(splatrel splatrel_version)
if(SPLATREL_PCH)
  target_precompile_headers(splatrel_tools REUSE_FROM splatrel_fields)
  target_precompile_headers(splatrel REUSE_FROM splatrel_fields)
endif()

# ---- tests ---------------------------------------------------------------------------------------
option(SPLATREL_TESTS "Build the test suite" ON)
if(SPLATREL_TESTS)
  enable_testing()
  find_package(Catch2 REQUIRED)
  include(Catch)
  add_library(catch_main STATIC tests/catch_main.cpp)
  target_link_libraries(catch_main PUBLIC Catch2::Catch2)
  # Catch2's runner is not what the sanitizer build checks: unoptimized and uninstrumented it compiles in seconds.
  if(SPLATREL_SANITIZE)
    target_compile_options(catch_main PRIVATE -O0 -fno-sanitize=all)
  endif()
  file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/test_*.cpp)
  add_executable(splatrel_tests ${TEST_SOURCES} tests/fuzz/fuzz_targets.cpp)
  target_link_libraries(splatrel_tests PRIVATE splatrel_tools catch_main)
  target_compile_definitions(splatrel_tests PRIVATE SPLATREL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                             SPLATREL_BINARY="$<TARGET_FILE:splatrel>")
  add_dependencies(splatrel_tests splatrel)
  if(SPLATREL_PCH)
    target_precompile_headers(splatrel_tests PRIVATE ${SPLATREL_PCH_STD} <nlohmann/json.hpp> <glm/glm.hpp> <Eigen/Dense> <catch2/catch.hpp>)
  endif()
  # --warn NoTests: a test name that matches nothing (e.g. one with a ";") fails instead of passing silently.
  # Two tiers: `ctest -L fast` for the edit loop (units, gradients, readers, small renders: every test not tagged
  # [slow]), the whole suite for CI; a test that takes seconds of fitting is tagged [slow] (README).
  # The slow tier first: a clean clone's ctest has no timings and runs the tests in this order, so the long fits start
  # early and the short tests fill the end of `-j2` (docs/perf.md, "CI").
  catch_discover_tests(splatrel_tests TEST_SPEC "[slow]" EXTRA_ARGS --warn NoTests PROPERTIES ENVIRONMENT "SPLATREL_VALIDATION=1" LABELS slow)
  catch_discover_tests(splatrel_tests TEST_SPEC "~[slow]" EXTRA_ARGS --warn NoTests PROPERTIES ENVIRONMENT "SPLATREL_VALIDATION=1" LABELS fast)
  # The suite's host-only tests (readers, fuzz replay, checkpoints, options, supervision parsers, text encoders):
  # the sanitizer build CI runs (these files and what they use, not the whole engine).
  if(SPLATREL_SANITIZE)
    add_executable(splatrel_sanitized_tests tests/test_fuzz_replay.cpp tests/test_checkpoint.cpp tests/test_io.cpp tests/test_options.cpp
                   tests/test_llm_answer.cpp tests/test_text_encoder.cpp tests/test_http_server.cpp tests/fuzz/fuzz_targets.cpp
                   engine/io/base64.cpp engine/io/json_file.cpp engine/io/checkpoint.cpp engine/io/dataset.cpp engine/io/dataset_blender.cpp engine/io/dataset_colmap.cpp
                   engine/io/dataset_nerfstudio.cpp engine/io/dataset_transforms.cpp engine/io/image_io.cpp engine/io/ply_header.cpp
                   engine/io/ply_io.cpp engine/raster/gaussian_model.cpp
                   engine/scene/gltf_loader.cpp fields/supervision/mask_io.cpp fields/supervision/relationship_store.cpp
                   fields/supervision/text_encoder.cpp fields/supervision/wordnet_encoder.cpp fields/supervision/wordnet.cpp fields/supervision/http_client.cpp fields/supervision/llm_answer.cpp
                   fields/supervision/relaxed_json.cpp fields/field_decoders.cpp fields/field_options.cpp fields/heads/mlp.cpp fields/supervision/pair_sampler.cpp
                   fields/supervision/supervision_layout.cpp engine/train/fit_options.cpp engine/train/fit_preset.cpp tools/run_files.cpp tools/http_server.cpp tools/http_request.cpp)
    target_include_directories(splatrel_sanitized_tests PRIVATE ${CMAKE_SOURCE_DIR})
    target_link_libraries(splatrel_sanitized_tests PRIVATE catch_main OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json glm::glm
                          TinyGLTF::TinyGLTF CURL::libcurl Eigen3::Eigen Threads::Threads)
    target_compile_definitions(splatrel_sanitized_tests PRIVATE SPLATREL_SOURCE_DIR="${CMAKE_SOURCE_DIR}" EIGEN_DONT_PARALLELIZE)
    if(SPLATREL_PCH)
      target_precompile_headers(splatrel_sanitized_tests PRIVATE ${SPLATREL_PCH_STD} <nlohmann/json.hpp> <glm/glm.hpp> <Eigen/Dense> <catch2/catch.hpp>)
    endif()
  endif()
  # Layering: engine/ includes nothing of fields/ or tools/, fields/ nothing of tools/.
  add_test(NAME layering COMMAND ${CMAKE_SOURCE_DIR}/tools/check_layering.sh ${CMAKE_SOURCE_DIR})
  set_tests_properties(layering PROPERTIES LABELS fast)
  # Format: every C++ source in the style of .clang-format (tools/format.sh applies it); skipped without clang-format.
  add_test(NAME format COMMAND ${CMAKE_SOURCE_DIR}/tools/check_format.sh ${CMAKE_SOURCE_DIR})
  set_tests_properties(format PROPERTIES LABELS fast SKIP_RETURN_CODE 77)
endif()

# ---- fuzzing: libFuzzer targets for every input reader (clang; tests/fuzz/README.md) --------------------------
if(SPLATREL_FUZZ)
  add_executable(splatrel_fuzz tests/fuzz/fuzz_main.cpp tests/fuzz/fuzz_targets.cpp tools/run_files.cpp tools/http_server.cpp tools/http_request.cpp)
  target_link_libraries(splatrel_fuzz PRIVATE splatrel_fields)
  target_compile_definitions(splatrel_fuzz PRIVATE SPLATREL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_compile_options(splatrel_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_options(splatrel_fuzz PRIVATE -fsanitize=fuzzer)
endif()
