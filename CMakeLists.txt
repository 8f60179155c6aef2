cmake_minimum_required(VERSION 3.25)

project(vdbrecon
    VERSION 0.1.0
    DESCRIPTION "Point clouds to surfaces through sparse OpenVDB volumes"
    LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# The fuzz build is a build of its own: the readers and their libFuzzer targets only
# (tests/fuzz/CMakeLists.txt; scripts/fuzz.sh runs it).
option(VDBRECON_FUZZ "Build only the libFuzzer targets of tests/fuzz (needs clang)" OFF)
if(VDBRECON_FUZZ)
    add_subdirectory(tests/fuzz)
    return()
endif()

option(VDBRECON_BUILD_TESTS "Build the GoogleTest suites" ON)
# The modules are shared libraries so that their private dependencies (nlohmann-json, Eigen,
# nanoflann, Qhull, libpng, OpenEXR, MPI) never reach a consumer's link line; OpenVDB and TBB
# are public (headers name their types).
option(BUILD_SHARED_LIBS "Build the module libraries as shared libraries" ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Installed executables and libraries find their siblings relative to themselves.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(TBB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
find_package(Qhull 8 REQUIRED)
find_package(meshoptimizer 0.18 REQUIRED)
find_package(PNG REQUIRED)
find_package(OpenEXR 3 REQUIRED)
# Debian ships OpenVDB's find module (not a config package) in its own folder.
find_path(VDBRECON_OPENVDB_MODULE_DIR FindOpenVDB.cmake
    PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/lib/cmake/OpenVDB
          /usr/local/lib/cmake/OpenVDB /usr/local/lib64/cmake/OpenVDB
    NO_DEFAULT_PATH)
list(APPEND CMAKE_MODULE_PATH "${VDBRECON_OPENVDB_MODULE_DIR}")
find_package(OpenVDB 10 REQUIRED)

# The executable's allocator (cli/CMakeLists.txt). Off for sanitizer builds, whose own
# allocator must serve every call.
option(VDBRECON_MIMALLOC "Link the vdbrecon executable with mimalloc" ON)

# Tiles across processes and nodes (mpirun -np N vdbrecon reconstruct ... --tile-size S).
option(VDBRECON_MPI "Build MPI support for tiled runs when MPI is found" ON)
if(VDBRECON_MPI)
    find_package(MPI COMPONENTS CXX)
    if(NOT MPI_CXX_FOUND)
        message(STATUS "vdbrecon: MPI not found; tiled runs use one process")
    endif()
endif()

# x86-64-v2 (every x86-64 CPU since 2009) gives the POPCNT instruction that marching cubes
# counts vertices with; without it std::popcount is a library call (measured: 3 % of the
# extraction time).
option(VDBRECON_X86_64_V2 "Target x86-64-v2 (POPCNT, SSE4.2) on x86-64" ON)
if(VDBRECON_X86_64_V2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
    add_compile_options(-march=x86-64-v2)
endif()

# Compiler warnings for the project's own targets only.
add_library(vdbrecon_warnings INTERFACE)
target_compile_options(vdbrecon_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
    # GCC 12 reports std::string concatenation at -O3 as overlapping memcpy (GCC bug 105329).
    $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

# One library per module (base, volume, mesh, engine; base lives in volume/base): target
# vdbrecon_NAME, alias and export name vdbrecon::NAME, public
# headers in NAME/include, installed with the package.
function(vdbrecon_add_module name)
    cmake_parse_arguments(ARG "" "" "SOURCES" ${ARGN})
    set(target vdbrecon_${name})
    add_library(${target} ${ARG_SOURCES})
    add_library(vdbrecon::${name} ALIAS ${target})
    set_target_properties(${target} PROPERTIES
        EXPORT_NAME ${name}
        OUTPUT_NAME ${target}
        VERSION ${PROJECT_VERSION}
        SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
    target_include_directories(${target} PUBLIC
        $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
        $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_compile_features(${target} PUBLIC cxx_std_20)
    target_compile_definitions(${target} PRIVATE VDBRECON_VERSION="${PROJECT_VERSION}")
    install(TARGETS ${target} EXPORT vdbreconTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
    install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()

add_subdirectory(volume)
add_subdirectory(mesh)
add_subdirectory(engine)
add_subdirectory(cli)

if(VDBRECON_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
endif()

# Exported package: find_package(vdbrecon) gives vdbrecon::base, vdbrecon::volume,
# vdbrecon::mesh and vdbrecon::engine. The config file is generated here so the fixed top-level layout needs no
# cmake/ folder. OpenVDB is a public dependency (volume's headers name its grid types).
set(VDBRECON_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/vdbrecon")
install(EXPORT vdbreconTargets
    NAMESPACE vdbrecon::
    DESTINATION "${VDBRECON_CMAKE_DIR}")
file(WRITE "${PROJECT_BINARY_DIR}/vdbreconConfig.cmake.in" [[
@PACKAGE_INIT@
include(CMakeFindDependencyMacro)
list(APPEND CMAKE_MODULE_PATH "@VDBRECON_OPENVDB_MODULE_DIR@")
find_dependency(TBB)
find_dependency(OpenVDB 10)
include("${CMAKE_CURRENT_LIST_DIR}/vdbreconTargets.cmake")
check_required_components(vdbrecon)
]])
configure_package_config_file(
    "${PROJECT_BINARY_DIR}/vdbreconConfig.cmake.in"
    "${PROJECT_BINARY_DIR}/vdbreconConfig.cmake"
    INSTALL_DESTINATION "${VDBRECON_CMAKE_DIR}")
write_basic_package_version_file(
    "${PROJECT_BINARY_DIR}/vdbreconConfigVersion.cmake"
    COMPATIBILITY SameMinorVersion)
install(FILES
    "${PROJECT_BINARY_DIR}/vdbreconConfig.cmake"
    "${PROJECT_BINARY_DIR}/vdbreconConfigVersion.cmake"
    DESTINATION "${VDBRECON_CMAKE_DIR}")
