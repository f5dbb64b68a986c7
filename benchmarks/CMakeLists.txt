find_package(benchmark REQUIRED)
# Benchmarks read their peer models (benchmarks/*_mujoco.xml) from the source tree.
add_compile_definitions(ELEMENTAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# One program per component: benchmarks/<component>_bench.cpp -> bench_<component>.
add_executable(bench_env env_bench.cpp)
target_link_libraries(bench_env PRIVATE elemental::physics benchmark::benchmark)
elemental_own_target(bench_env)

# Ant: Bullet steps/s and its MuJoCo peer (Debian's libmujoco-dev, scripts/install-bench-deps.sh).
# MuJoCo's CMake package names a qhull include folder Debian does not ship, so the library is
# located directly; without it bench_ant measures Bullet alone.
add_executable(bench_ant ant_bench.cpp)
target_link_libraries(bench_ant PRIVATE elemental::physics benchmark::benchmark)
find_library(ELEMENTAL_MUJOCO_LIB mujoco)
find_path(ELEMENTAL_MUJOCO_INCLUDE mujoco/mujoco.h)
if(ELEMENTAL_MUJOCO_LIB AND ELEMENTAL_MUJOCO_INCLUDE)
  target_include_directories(bench_ant PRIVATE ${ELEMENTAL_MUJOCO_INCLUDE})
  target_link_libraries(bench_ant PRIVATE ${ELEMENTAL_MUJOCO_LIB})
  target_compile_definitions(bench_ant PRIVATE ELEMENTAL_HAVE_MUJOCO=1)
endif()
elemental_own_target(bench_ant)

# PPO: minibatch update ns/sample and inference ns/observation (peer: ppo_torch_peer.py).
add_executable(bench_ppo ppo_bench.cpp)
target_link_libraries(bench_ppo PRIVATE elemental::physics benchmark::benchmark)
elemental_own_target(bench_ppo)

# Rendering: ms per 512x512 frame (OSMesa/llvmpipe), per superimposed / keyframe picture, PNG encode.
add_executable(bench_render render_bench.cpp)
target_link_libraries(bench_render PRIVATE elemental::render benchmark::benchmark)
elemental_own_target(bench_render)

# Feature-function JIT: compile cold / cached, sandboxed probe, per-state module vs host evaluation.
add_executable(bench_features features_bench.cpp)
target_link_libraries(bench_features PRIVATE elemental::elemental benchmark::benchmark)
elemental_own_target(bench_features)

# BallBalance, Quadcopter and Anymal: Bullet steps/s beside their MuJoCo peers (benchmarks/<task>_mujoco.xml);
# Humanoid beside Debian's model/humanoid/humanoid.xml (libmujoco-samples) given nv_humanoid's numbers.
foreach(task ballbalance quadcopter anymal humanoid)
  add_executable(bench_${task} ${task}_bench.cpp)
  target_link_libraries(bench_${task} PRIVATE elemental::physics benchmark::benchmark)
  if(ELEMENTAL_MUJOCO_LIB AND ELEMENTAL_MUJOCO_INCLUDE)
    target_include_directories(bench_${task} PRIVATE ${ELEMENTAL_MUJOCO_INCLUDE})
    target_link_libraries(bench_${task} PRIVATE ${ELEMENTAL_MUJOCO_LIB})
    target_compile_definitions(bench_${task} PRIVATE ELEMENTAL_HAVE_MUJOCO=1)
  endif()
  elemental_own_target(bench_${task})
endforeach()

# FrankaCabinet: Bullet steps/s, with and without the 16 props (no MuJoCo peer yet).
add_executable(bench_franka_cabinet franka_cabinet_bench.cpp)
target_link_libraries(bench_franka_cabinet PRIVATE elemental::physics benchmark::benchmark)
elemental_own_target(bench_franka_cabinet)

# AllegroHand: Bullet steps/s at the task's 20 and at 10 solver iterations, beside MuJoCo on an MJCF
# generated from the task's numbers.
add_executable(bench_allegro_hand allegro_hand_bench.cpp)
target_link_libraries(bench_allegro_hand PRIVATE elemental::physics benchmark::benchmark)
if(ELEMENTAL_MUJOCO_LIB AND ELEMENTAL_MUJOCO_INCLUDE)
  target_include_directories(bench_allegro_hand PRIVATE ${ELEMENTAL_MUJOCO_INCLUDE})
  target_link_libraries(bench_allegro_hand PRIVATE ${ELEMENTAL_MUJOCO_LIB})
  target_compile_definitions(bench_allegro_hand PRIVATE ELEMENTAL_HAVE_MUJOCO=1)
endif()
elemental_own_target(bench_allegro_hand)

# ShadowHand: Bullet steps/s with the pen and with the block, beside MuJoCo on an MJCF generated from
# the task's numbers (the pen).
add_executable(bench_shadow_hand shadow_hand_bench.cpp)
target_link_libraries(bench_shadow_hand PRIVATE elemental::physics benchmark::benchmark)
if(ELEMENTAL_MUJOCO_LIB AND ELEMENTAL_MUJOCO_INCLUDE)
  target_include_directories(bench_shadow_hand PRIVATE ${ELEMENTAL_MUJOCO_INCLUDE})
  target_link_libraries(bench_shadow_hand PRIVATE ${ELEMENTAL_MUJOCO_LIB})
  target_compile_definitions(bench_shadow_hand PRIVATE ELEMENTAL_HAVE_MUJOCO=1)
endif()
elemental_own_target(bench_shadow_hand)
