# vdbrecon::mesh — triangle meshes and their files (PLY, OBJ, STL), the marching-cubes table
# and extractor, mesh checks, gap closing, simplification, convex hulls and planar polygons.
vdbrecon_add_module(mesh SOURCES
    src/GapClosing.cpp
    src/Hull.cpp
    src/MarchingCubes.cpp
    src/MarchingCubesTable.cpp
    src/MeshCheck.cpp
    src/MeshIo.cpp
    src/MeshReaders.cpp
    src/MeshStreams.cpp
    src/PlanarPolygon.cpp
    src/Simplify.cpp
    src/Triangulate.cpp)
target_link_libraries(vdbrecon_mesh
    PUBLIC vdbrecon::volume
    PRIVATE TBB::tbb Qhull::qhull_r meshoptimizer::meshoptimizer $<BUILD_INTERFACE:vdbrecon_warnings>)
