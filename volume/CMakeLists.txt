add_subdirectory(base)

# vdbrecon::volume — sparse volumes: oriented points splatted into narrow-band level sets,
# level-set operations, .vdb files.
vdbrecon_add_module(volume SOURCES
    src/LevelSetOps.cpp
    src/Splat.cpp
    src/VdbIo.cpp)
target_link_libraries(vdbrecon_volume
    PUBLIC vdbrecon::base OpenVDB::openvdb
    PRIVATE TBB::tbb $<BUILD_INTERFACE:vdbrecon_warnings>)
# The splat kernel is also built for AVX2 and AVX-512 at run time (see src/Splat.cpp): without
# contraction into fused multiply-adds both builds round alike, so grids do not depend on the
# CPU.
set_source_files_properties(src/Splat.cpp PROPERTIES COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>")
