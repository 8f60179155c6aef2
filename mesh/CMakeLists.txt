# vdbrecon::mesh — triangle meshes, the PLY format shared with point files, mesh readers and
# writers, the marching-cubes table and extractor, mesh checks.
add_library(vdbrecon_mesh
    src/MarchingCubes.cpp
    src/MarchingCubesTable.cpp
    src/MeshCheck.cpp
    src/MeshIo.cpp
    src/MeshReaders.cpp
    src/PlyFormat.cpp)
add_library(vdbrecon::mesh ALIAS vdbrecon_mesh)
set_target_properties(vdbrecon_mesh PROPERTIES
    EXPORT_NAME mesh
    OUTPUT_NAME vdbrecon_mesh
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
target_include_directories(vdbrecon_mesh PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(vdbrecon_mesh PRIVATE VDBRECON_VERSION="${PROJECT_VERSION}")
target_link_libraries(vdbrecon_mesh
    PUBLIC vdbrecon::volume
    PRIVATE TBB::tbb $<BUILD_INTERFACE:vdbrecon_warnings>)

install(TARGETS vdbrecon_mesh EXPORT vdbreconTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
