# vdbrecon::volume — the bottom module: project error types, small value types, file I/O
# primitives shared by every format (streamed input, atomic output), .vdb I/O and splatting.
vdbrecon_add_module(volume SOURCES
    src/AtomicFile.cpp
    src/InputFile.cpp
    src/LevelSetOps.cpp
    src/Memory.cpp
    src/Splat.cpp
    src/VdbIo.cpp)
target_link_libraries(vdbrecon_volume
    PUBLIC OpenVDB::openvdb
    PRIVATE TBB::tbb $<BUILD_INTERFACE:vdbrecon_warnings>)
# The splat kernel is also built for AVX2 at run time (see Splat.cpp): without contraction into
# fused multiply-adds both builds round alike, so grids do not depend on the CPU.
set_source_files_properties(src/Splat.cpp PROPERTIES COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>")
