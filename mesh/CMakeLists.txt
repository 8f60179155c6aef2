# vdbrecon::mesh — triangle meshes, the PLY format shared with point files, mesh readers and
# writers, the marching-cubes table and extractor, mesh checks.
vdbrecon_add_module(mesh SOURCES
    src/Hull.cpp
    src/ImageIo.cpp
    src/MarchingCubes.cpp
    src/MarchingCubesTable.cpp
    src/MeshCheck.cpp
    src/MeshIo.cpp
    src/MeshReaders.cpp
    src/PlanarPolygon.cpp
    src/PlyFormat.cpp
    src/Render.cpp)
target_link_libraries(vdbrecon_mesh
    PUBLIC vdbrecon::volume
    PRIVATE TBB::tbb Qhull::qhull_r PNG::PNG OpenEXR::OpenEXR $<BUILD_INTERFACE:vdbrecon_warnings>)
