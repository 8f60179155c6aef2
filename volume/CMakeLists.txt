# vdbrecon::volume — the bottom module: project error types, small value types, file I/O
# primitives shared by every format (streamed input, atomic output), and (as the engine grows)
# OpenVDB grids, splatting and .vdb I/O.
add_library(vdbrecon_volume
    src/AtomicFile.cpp
    src/InputFile.cpp
    src/Memory.cpp
    src/Splat.cpp
    src/VdbIo.cpp)
add_library(vdbrecon::volume ALIAS vdbrecon_volume)
set_target_properties(vdbrecon_volume PROPERTIES
    EXPORT_NAME volume
    OUTPUT_NAME vdbrecon_volume
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
target_include_directories(vdbrecon_volume PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(vdbrecon_volume PUBLIC cxx_std_20)
target_link_libraries(vdbrecon_volume
    PUBLIC OpenVDB::openvdb
    PRIVATE TBB::tbb $<BUILD_INTERFACE:vdbrecon_warnings>)

install(TARGETS vdbrecon_volume EXPORT vdbreconTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
