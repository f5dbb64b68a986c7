find_package(CLI11 REQUIRED)
add_executable(elemental_cli elemental.cpp)
set_target_properties(elemental_cli PROPERTIES OUTPUT_NAME elemental RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(elemental_cli PRIVATE elemental::elemental elemental::physics elemental::render
                      elemental::vlm CLI11::CLI11)
elemental_own_target(elemental_cli)

# A small OpenAI-compatible server with generated feature-function replies (not a model), for
# trying `--vlm openai` end to end: OPENAI_BASE_URL=http://127.0.0.1:PORT/v1.
if(NOT TARGET PkgConfig::elemental_httplib)
  pkg_check_modules(elemental_httplib REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
endif()
add_executable(fake_vlm_server fake_vlm_server.cpp)
set_target_properties(fake_vlm_server PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(fake_vlm_server PRIVATE elemental::elemental PkgConfig::elemental_httplib CLI11::CLI11)
elemental_own_target(fake_vlm_server)

# The "add your own task" example: a user-defined Bullet task run through ElementalLoop.
add_executable(custom_task custom_task.cpp)
set_target_properties(custom_task PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(custom_task PRIVATE elemental::elemental elemental::physics elemental::render elemental::vlm
                      CLI11::CLI11)
elemental_own_target(custom_task)
