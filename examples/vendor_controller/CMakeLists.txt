# A vendor controller built against an INSTALLED semsafe (C ABI only):
#   cmake -S examples/vendor_controller -B build-vendor -DCMAKE_PREFIX_PATH=<semsafe prefix>
#   cmake --build build-vendor && build-vendor/vendor_controller <prefix>/share/semsafe/models/cells/dual_ur.json
cmake_minimum_required(VERSION 3.16)
project(semsafe_vendor_controller CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(semsafe 0.1 REQUIRED)
find_package(Threads REQUIRED)
add_executable(vendor_controller vendor_controller.cpp)
target_compile_options(vendor_controller PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(vendor_controller PRIVATE semsafe::semsafe Threads::Threads)
