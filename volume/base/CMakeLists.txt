# vdbrecon::base — the foundation every module stands on, with no OpenVDB: error types, value
# types, buffers and huge pages, streamed input and atomic output files, fixed-endian binary
# I/O, the local frame, the parallel-for helper, the PLY format (points and meshes share it)
# and PNG/EXR pictures.
vdbrecon_add_module(base SOURCES
    src/AtomicFile.cpp
    src/ImageIo.cpp
    src/InputFile.cpp
    src/Memory.cpp
    src/PlyFormat.cpp)
target_link_libraries(vdbrecon_base
    PUBLIC TBB::tbb
    PRIVATE PNG::PNG OpenEXR::OpenEXR $<BUILD_INTERFACE:vdbrecon_warnings>)
