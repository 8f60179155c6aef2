add_subdirectory(base)

# vdbrecon::volume — sparse volumes: oriented points splatted into narrow-band level sets,
# level-set operations, .vdb files.
set(VDBRECON_SPLAT_SOURCES
    src/Splat.cpp
    src/splat/Bucketing.cpp
    src/splat/Creases.cpp
    src/splat/Curvature.cpp
    src/splat/Kernel.cpp)
vdbrecon_add_module(volume SOURCES
    src/LevelSetOps.cpp
    src/VdbIo.cpp
    ${VDBRECON_SPLAT_SOURCES})
target_include_directories(vdbrecon_volume PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(vdbrecon_volume
    PUBLIC vdbrecon::base OpenVDB::openvdb
    PRIVATE TBB::tbb $<BUILD_INTERFACE:vdbrecon_warnings>)
# The splat kernel is also built for AVX2 and AVX-512 at run time (src/splat/Kernel.cpp):
# without contraction into fused multiply-adds every build rounds alike, so grids do not
# depend on the CPU.
set_source_files_properties(${VDBRECON_SPLAT_SOURCES} PROPERTIES
    COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>")
