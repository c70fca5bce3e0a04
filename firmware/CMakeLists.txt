# Host build of the rig board's firmware core (the board itself: board/due, PlatformIO).
#
#   cmake -S firmware -B firmware/build/host -DCMAKE_BUILD_TYPE=Release
#   cmake --build firmware/build/host -j2
#   ctest --test-dir firmware/build/host --output-on-failure
#
# Targets: ahis_fw_core (the portable core, no allocation, no exceptions/RTTI),
# fw_core_tests (its unit tests), fw_codec (framing/decoder driven from stdin, for
# the Python cross-checks), ahis_fw_host (the firmware on a pty with a simulated
# analog front end on its stdin/stdout).
cmake_minimum_required(VERSION 3.16)
project(ahis_rig_firmware CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

add_library(ahis_fw_core STATIC
  core/src/crc16.cpp
  core/src/framing.cpp
  core/src/firmware.cpp)
target_include_directories(ahis_fw_core PUBLIC core/include)
# The core is built as it is on the board: no exceptions, no RTTI, warnings are errors.
target_compile_options(ahis_fw_core PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Werror
                       -fno-exceptions -fno-rtti)

add_executable(fw_core_tests tests/test_core.cpp)
target_link_libraries(fw_core_tests PRIVATE ahis_fw_core)
target_compile_options(fw_core_tests PRIVATE -Wall -Wextra)

add_executable(fw_codec host/fw_codec.cpp)
target_link_libraries(fw_codec PRIVATE ahis_fw_core)

add_executable(ahis_fw_host host/fw_host.cpp)
target_link_libraries(ahis_fw_host PRIVATE ahis_fw_core)
target_compile_options(ahis_fw_host PRIVATE -Wall -Wextra)

enable_testing()
add_test(NAME fw_core_tests COMMAND fw_core_tests)
