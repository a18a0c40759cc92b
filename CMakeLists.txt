cmake_minimum_required(VERSION 3.18)
project(yade_ext LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# -O3 without -ffast-math: results must stay IEEE-reproducible between runs and thread counts.
# -fno-math-errno changes no result (sqrt stays IEEE sqrt); it only drops the errno call path after each sqrt.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG -fno-semantic-interposition -fno-math-errno")
# -ffp-contract=off everywhere: the vectorised contact pass (Highway) compiles code for AVX2/AVX-512 targets,
# which have FMA; GCC's default -ffp-contract=fast would fuse a*b + c there and the lanes would no longer give
# the scalar kernels' bits. On the baseline x86-64 target (no FMA) the flag changes nothing.
add_compile_options(-ffp-contract=off)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
option(YADEEXT_NATIVE_ARCH "Tune for the build machine (-march=native)" OFF)
if(YADEEXT_NATIVE_ARCH)
  add_compile_options(-march=native)
endif()

find_package(OpenMP REQUIRED)
# Google Highway (Debian libhwy-dev): SIMD with runtime dispatch for the vectorised contact pass
find_package(hwy 1.0 REQUIRED)
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development NumPy)
find_package(Boost 1.74 REQUIRED COMPONENTS python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR} numpy${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR})

# Correctly rounded sin, cos, exp, log, pow ... (GNU MPFR, Debian libmpfr-dev): the same bits on every
# machine, where libm's and NumPy's CPU-dispatched variants differ (yade-ext/include/yadeext/util/crmath.hpp).
find_library(MPFR_LIBRARY mpfr REQUIRED)
find_path(MPFR_INCLUDE_DIR mpfr.h REQUIRED)
add_library(yadeext_crmath STATIC yade-ext/src/crmath.cpp)
target_include_directories(yadeext_crmath PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/yade-ext/include ${MPFR_INCLUDE_DIR})
target_link_libraries(yadeext_crmath PUBLIC ${MPFR_LIBRARY})
set_target_properties(yadeext_crmath PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(yadeext_crmath PRIVATE -Wall -Wextra)

# Contact core: headers, no engine, no Python, no global state (its few transcendental calls, once per
# material pair, go through yadeext_crmath).
add_library(yadeext_contact INTERFACE)
target_include_directories(yadeext_contact INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/yade-ext/include)
target_link_libraries(yadeext_contact INTERFACE yadeext_crmath)

# simd_contacts.cpp and simd_advance.cpp are compiled once per Highway target (AVX3, AVX2, SSE4, EMU128; SSSE3 left out: SSE4 covers
# the same machines but for a few 2008-era CPUs) and dispatched at run time.
add_library(yadeext_engine STATIC yade-ext/src/engine.cpp yade-ext/src/simd_contacts.cpp yade-ext/src/simd_advance.cpp)
target_link_libraries(yadeext_engine PUBLIC yadeext_contact OpenMP::OpenMP_CXX hwy::hwy)
target_include_directories(yadeext_engine PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/yade-ext/src)  # HWY_TARGET_INCLUDE
set_source_files_properties(yade-ext/src/simd_contacts.cpp yade-ext/src/simd_advance.cpp PROPERTIES COMPILE_DEFINITIONS "HWY_DISABLED_TARGETS=HWY_SSSE3")
target_compile_options(yadeext_engine PRIVATE -Wall -Wextra)

# Boost.Python module, written next to the pure-Python package (git-ignored).
add_library(_yadeext MODULE yade-ext/src/python_module.cpp)
target_link_libraries(_yadeext PRIVATE yadeext_engine Boost::python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR}
                      Boost::numpy${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR} Python3::Python Python3::NumPy)
set(YADEEXT_MODULE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/yade-ext/python/yadeext CACHE PATH "where _yadeext.so is placed")
set_target_properties(_yadeext PROPERTIES PREFIX "" SUFFIX ".so" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/module)
# copy then rename: a running Python that has the old module mapped keeps a valid file
add_custom_command(TARGET _yadeext POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:_yadeext> ${YADEEXT_MODULE_DIR}/._yadeext.so.tmp
  COMMAND ${CMAKE_COMMAND} -E rename ${YADEEXT_MODULE_DIR}/._yadeext.so.tmp ${YADEEXT_MODULE_DIR}/_yadeext.so)

# Boost.Python module _meshcheck (CGAL checks of user meshes), separate from _yadeext so that CGAL's
# headers and compile time stay out of the engine. CGAL 5.5 is header-only (Debian libcgal-dev, with
# GMP/MPFR); without it the module is not built and tests/python/test_mesh_check.py skips.
# Placed in YADEEXT_MODULE_DIR next to _yadeext.so (copy, then rename, as above).
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL 5.5 QUIET)
if(CGAL_FOUND)
  add_library(_meshcheck MODULE yade-ext/src/mesh_check.cpp)
  target_link_libraries(_meshcheck PRIVATE CGAL::CGAL Boost::python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR}
                        Boost::numpy${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR} Python3::Python Python3::NumPy)
  target_compile_options(_meshcheck PRIVATE -Wall -Wextra)
  set_target_properties(_meshcheck PROPERTIES PREFIX "" SUFFIX ".so" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/module)
  add_custom_command(TARGET _meshcheck POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:_meshcheck> ${YADEEXT_MODULE_DIR}/._meshcheck.so.tmp
    COMMAND ${CMAKE_COMMAND} -E rename ${YADEEXT_MODULE_DIR}/._meshcheck.so.tmp ${YADEEXT_MODULE_DIR}/_meshcheck.so)
else()
  message(WARNING "CGAL >= 5.5 not found (Debian: libcgal-dev): _meshcheck (STL mesh checks) is not built")
endif()

# C++ unit tests (GoogleTest from Debian's googletest / libgtest-dev).
enable_testing()
# REQUIRED: the README set-up installs GoogleTest, so a missing one stops the configure step instead of
# leaving a build without C++ tests (ctest runs with --no-tests=error for the same reason).
find_package(GTest REQUIRED)
file(GLOB YADEEXT_CPP_TESTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/*.cpp)
add_executable(yadeext_cpp_tests ${YADEEXT_CPP_TESTS})
target_link_libraries(yadeext_cpp_tests PRIVATE yadeext_engine GTest::gtest GTest::gtest_main)
include(GoogleTest)
gtest_discover_tests(yadeext_cpp_tests)

# Test-only build of _yadeext with the toy damping model of yade-ext/include/yadeext/contact/registry.hpp
# compiled in (YADEEXT_TOY_MODEL), written to build/toy_model/ and never next to the package:
# tests/python/test_registry.py loads it into a copy of the package in a subprocess, proving that one
# registry entry reaches every Python table (docs/adding_a_contact_model.md). The engine is compiled
# again with the same definition (the registry's tables are inline: one definition per program), from
# the engine target's own sources and options.
get_target_property(YADEEXT_ENGINE_SOURCES yadeext_engine SOURCES)
get_target_property(YADEEXT_ENGINE_OPTIONS yadeext_engine COMPILE_OPTIONS)
add_library(yadeext_engine_toy STATIC EXCLUDE_FROM_ALL ${YADEEXT_ENGINE_SOURCES})
target_link_libraries(yadeext_engine_toy PUBLIC yadeext_contact OpenMP::OpenMP_CXX hwy::hwy)
target_include_directories(yadeext_engine_toy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/yade-ext/src)  # HWY_TARGET_INCLUDE
target_compile_definitions(yadeext_engine_toy PUBLIC YADEEXT_TOY_MODEL)
if(YADEEXT_ENGINE_OPTIONS)
  target_compile_options(yadeext_engine_toy PRIVATE ${YADEEXT_ENGINE_OPTIONS})
endif()
add_library(_yadeext_toy MODULE EXCLUDE_FROM_ALL yade-ext/src/python_module.cpp)
target_link_libraries(_yadeext_toy PRIVATE yadeext_engine_toy Boost::python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR}
                      Boost::numpy${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR} Python3::Python Python3::NumPy)
set_target_properties(_yadeext_toy PROPERTIES OUTPUT_NAME _yadeext PREFIX "" SUFFIX ".so"
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/toy_model)
