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
