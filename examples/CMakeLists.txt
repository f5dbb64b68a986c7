find_package(CLI11 REQUIRED)
add_executable(elemental_cli elemental.cpp)
set_target_properties(elemental_cli PROPERTIES OUTPUT_NAME elemental RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(elemental_cli PRIVATE elemental::elemental elemental::physics elemental::render
                      elemental::vlm CLI11::CLI11)
elemental_own_target(elemental_cli)
