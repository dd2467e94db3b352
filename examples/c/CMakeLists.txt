# The C controller against iceoryx2's C bindings (iceoryx2-c, built from the
# iceoryx2 0.10 source tree with CMake; see README.md). Not part of this
# repository's build or CI.
cmake_minimum_required(VERSION 3.22)
project(revctl_c_controller LANGUAGES C)

find_package(iceoryx2-c 0.10 REQUIRED)

add_executable(revctl_controller controller.c)
target_include_directories(revctl_controller PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../daemon/include)
target_compile_features(revctl_controller PRIVATE c_std_11)
target_link_libraries(revctl_controller iceoryx2-c::static-lib)
