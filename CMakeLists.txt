cmake_minimum_required(VERSION 3.25)
project(elemental VERSION 0.1.0 DESCRIPTION "ELEMENTAL: VLM-written features + MaxEnt IRL, header-only C++20"
        LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(ELEMENTAL_BUILD_TESTS "Build elemental's tests" ${PROJECT_IS_TOP_LEVEL})
option(ELEMENTAL_BUILD_EXAMPLES "Build the elemental command and examples" ${PROJECT_IS_TOP_LEVEL})
option(ELEMENTAL_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(ELEMENTAL_NATIVE "Compile our own targets with -march=native" ON)

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # An -O0 network is ~100x slower; tests and the CLI are always built optimised.
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(PkgConfig REQUIRED)

# ---- the framework: one INTERFACE target, nothing pushed onto consumers but include paths and
# the libraries the core headers need.
add_library(elemental INTERFACE)
add_library(elemental::elemental ALIAS elemental)
target_compile_features(elemental INTERFACE cxx_std_20)
target_include_directories(elemental INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/elemental-tasks>)
target_link_libraries(elemental INTERFACE Eigen3::Eigen nlohmann_json::nlohmann_json
                      OpenSSL::Crypto Threads::Threads ${CMAKE_DL_LIBS})
# The data (prompts, task configs) is found from the headers' own location (util/paths.hpp), so
# nothing about the install prefix is compiled into a consumer.

# Optional components, each a separate INTERFACE target so that a consumer who only uses the IRL
# math does not link Bullet, OSMesa or curl.
option(ELEMENTAL_BULLET_DOUBLE "Link Bullet's double-precision build (OFF: Debian's single-precision one)" ON)
include(cmake/elemental_deps.cmake)
add_library(elemental_physics INTERFACE)
add_library(elemental::physics ALIAS elemental_physics)
target_link_libraries(elemental_physics INTERFACE elemental PkgConfig::elemental_bullet)
set_target_properties(elemental_physics PROPERTIES EXPORT_NAME physics)

add_library(elemental_render INTERFACE)
add_library(elemental::render ALIAS elemental_render)
target_link_libraries(elemental_render INTERFACE elemental_physics PkgConfig::elemental_osmesa)
set_target_properties(elemental_render PROPERTIES EXPORT_NAME render)

add_library(elemental_vlm INTERFACE)
add_library(elemental::vlm ALIAS elemental_vlm)
target_link_libraries(elemental_vlm INTERFACE elemental CURL::libcurl)
set_target_properties(elemental_vlm PROPERTIES EXPORT_NAME vlm)

# ---- install / export
install(TARGETS elemental elemental_physics elemental_render elemental_vlm EXPORT elemental-targets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY tasks DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/elemental-tasks)
install(DIRECTORY tasks prompts DESTINATION ${CMAKE_INSTALL_DATADIR}/elemental OPTIONAL)
install(EXPORT elemental-targets NAMESPACE elemental:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/elemental)
configure_package_config_file(cmake/elementalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/elementalConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/elemental)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/elementalConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/elementalConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/elementalConfigVersion.cmake
              cmake/elemental_deps.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/elemental)

# ---- our own targets: warnings, -march and the optimisation level here only, never on the
# INTERFACE target.
# The level of our own programs (the command, its task module, the examples, the benchmarks),
# after the build type's flags (the last -O wins). -O2 gives the same numbers as Release's -O3 (no
# -ffast-math, FMA contraction off: the level changes no floating-point result) in ~12% less
# compile time (Cartpole's command unit: 76 CPU-s against 86); with the small-matrix kernels'
# loops unrolled explicitly (rl/small_gemm.hpp) the PPO update and Ant's step run as fast
# (README, "Performance"). Empty: the build type's flags.
set(ELEMENTAL_OPTIMIZATION "-O2" CACHE STRING "Optimisation flag of the command, examples and benchmarks (empty: the build type's)")
function(elemental_own_target tgt)
  # -Wmaybe-uninitialized: GCC 12 false positives inside Eigen's AVX-512 kernels.
  target_compile_options(${tgt} PRIVATE -Wall -Wextra -Wpedantic -Wno-unused-parameter -Wno-maybe-uninitialized)
  # GCC 12's AVX-512 intrinsics start results from an undefined register (`__m512 __Y = __Y;`) and
  # warn about it wherever they are inlined into non-system code (GCC bug 105593, fixed in 12.3):
  # dozens of "'__Y' is used uninitialized" from the MLP's kernels (rl/small_gemm.hpp).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 12.3)
    target_compile_options(${tgt} PRIVATE -Wno-uninitialized)
  endif()
  # No a*b+c fused into an FMA at the compiler's discretion: GCC's default (-ffp-contract=fast)
  # fuses where inlining happens to bring the operands together, so adding code to a translation
  # unit (a new task in tasks/all.hpp) changed the rounding of Ant's observation code, and Ant's
  # chaotic rollouts then diverged (seed-1 demonstrations: mean forward speed 1.76 vs 2.14 m/s
  # from two builds of the same Ant). With contraction off the two builds' demonstrations are
  # bit-identical (README, "Run directories"). Eigen's kernels use FMA explicitly either way.
  target_compile_options(${tgt} PRIVATE -ffp-contract=off)
  if(ELEMENTAL_NATIVE)
    target_compile_options(${tgt} PRIVATE -march=native)
  endif()
  if(ELEMENTAL_OPTIMIZATION)
    target_compile_options(${tgt} PRIVATE ${ELEMENTAL_OPTIMIZATION})
  endif()
endfunction()

if(ELEMENTAL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(ELEMENTAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ELEMENTAL_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
