cmake_minimum_required(VERSION 3.24)
project(hybridgi LANGUAGES CXX)

# HYBRIDGI_CUDA: AUTO builds the CUDA backend when nvcc is found, ON requires it
# (CI), OFF skips it. The same kernel sources are compiled for both.
set(HYBRIDGI_CUDA "AUTO" CACHE STRING "Build the CUDA backend: AUTO, ON or OFF")
option(HYBRIDGI_NATIVE "Tune the CPU code for the build machine (-march=native)" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

set(HG_USE_CUDA OFF)
if(NOT HYBRIDGI_CUDA STREQUAL "OFF")
  if(NOT CMAKE_CUDA_COMPILER AND EXISTS /usr/local/cuda/bin/nvcc)
    set(CMAKE_CUDA_COMPILER /usr/local/cuda/bin/nvcc)
  endif()
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    enable_language(CUDA)
    set(HG_USE_CUDA ON)
    # CMake < 3.27 does not know nvcc 12+'s C++20 flag; tell it.
    set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
    set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
  elseif(HYBRIDGI_CUDA STREQUAL "ON")
    message(FATAL_ERROR "HYBRIDGI_CUDA=ON but no CUDA compiler (nvcc) was found")
  endif()
endif()

# The closed sets' enums, name tables and include lists come from the HG_REGISTER line of each
# type's own file (cpp/tools/gen_registry.py): written at configure time, and again whenever one
# of those files changes (only files whose text changes are rewritten, so nothing else rebuilds).
set(HG_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(GLOB HG_TYPE_FILES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/hybridgi/bsdfs/*.h ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/hybridgi/lights/*.h
     ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/hybridgi/shapes/*.h ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/hybridgi/integrators/*.h
     ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/hybridgi/phase/*.h ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/hybridgi/media/*.h)
set(HG_GEN_CMD "${Python_EXECUTABLE}" ${CMAKE_CURRENT_SOURCE_DIR}/cpp/tools/gen_registry.py
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include ${HG_GEN_DIR})
execute_process(COMMAND ${HG_GEN_CMD} RESULT_VARIABLE hg_gen_rc)
if(NOT hg_gen_rc EQUAL 0)
  message(FATAL_ERROR "cpp/tools/gen_registry.py failed (see above)")
endif()
set(HG_GEN_HEADERS)
foreach(set component light shape integrator phase medium)
  list(APPEND HG_GEN_HEADERS ${HG_GEN_DIR}/hybridgi/generated/${set}_types.h ${HG_GEN_DIR}/hybridgi/generated/${set}_list.h)
endforeach()
add_custom_command(OUTPUT ${HG_GEN_DIR}/registry.stamp BYPRODUCTS ${HG_GEN_HEADERS}
                   COMMAND ${HG_GEN_CMD} COMMAND ${CMAKE_COMMAND} -E touch ${HG_GEN_DIR}/registry.stamp
                   DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/tools/gen_registry.py ${HG_TYPE_FILES} VERBATIM)
add_custom_target(hg_registry DEPENDS ${HG_GEN_DIR}/registry.stamp)

# The bindings by job: module and records, the Renderer's parts, the test hooks.
set(HG_SOURCES
    cpp/src/bindings/module.cpp cpp/src/bindings/records.cpp
    cpp/src/bindings/testing_bvh.cpp cpp/src/bindings/testing_lights.cpp cpp/src/bindings/testing_bsdf.cpp
    cpp/src/bindings/testing_media.cpp
    cpp/src/renderer/scene_upload.cpp cpp/src/renderer/light_setup.cpp cpp/src/renderer/bvh_manager.cpp
    cpp/src/renderer/film.cpp cpp/src/renderer/render.cpp cpp/src/renderer/device_mirror.cpp
    cpp/src/render_cpu.cpp)
if(HG_USE_CUDA)
  list(APPEND HG_SOURCES cpp/src/render_cuda.cu)
else()
  list(APPEND HG_SOURCES cpp/src/render_nocuda.cpp)
endif()

option(HYBRIDGI_PROFILE "Keep symbols in the module for profiling" OFF)
if(HYBRIDGI_PROFILE)
  nanobind_add_module(_core NB_STATIC NOSTRIP ${HG_SOURCES})
  target_compile_options(_core PRIVATE -g -fno-omit-frame-pointer)
else()
  nanobind_add_module(_core NB_STATIC ${HG_SOURCES})
endif()
target_include_directories(_core PRIVATE cpp/include cpp/src ${HG_GEN_DIR})
add_dependencies(_core hg_registry)
target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX)
target_compile_options(_core PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-O3 -fno-math-errno -ffp-contract=off -Wall -Wno-unused-function>)
if(HYBRIDGI_NATIVE)
  target_compile_options(_core PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-march=native>)
endif()

if(HG_USE_CUDA)
  # sm_90 (Hopper, H100/H200) at least; CUDA_RUNTIME_LIBRARY Static keeps the
  # module loadable on machines without the CUDA toolkit (libcuda is opened lazily).
  set_target_properties(_core PROPERTIES CUDA_ARCHITECTURES "90" CUDA_RUNTIME_LIBRARY Static)
  target_compile_options(_core PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda --expt-relaxed-constexpr -O3>)
  target_compile_definitions(_core PRIVATE HG_WITH_CUDA=1)
endif()
message(STATUS "hybridgi: CUDA backend ${HG_USE_CUDA}")

install(TARGETS _core LIBRARY DESTINATION hybridgi)
