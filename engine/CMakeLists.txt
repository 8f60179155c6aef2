# vdbrecon::engine — point clouds and their readers, normals, reconstruction, the report, the
# demo scene (and, as the engine grows, segmentation, tiling and the pipeline).
vdbrecon_add_module(engine SOURCES
    src/Cleanup.cpp
    src/DemoScene.cpp
    src/FileSummary.cpp
    src/LasPointReader.cpp
    src/Normals.cpp
    src/PcdPointReader.cpp
    src/PlyPointReader.cpp
    src/PointCloud.cpp
    src/PointCloudIo.cpp
    src/Preview.cpp
    src/PointReader.cpp
    src/Reconstruct.cpp
    src/Report.cpp
    src/Segment.cpp
    src/SegmentFiles.cpp
    src/TextPointReader.cpp
    src/TileMpi.cpp
    src/Tiles.cpp
    src/VolumeMeshing.cpp)
target_link_libraries(vdbrecon_engine
    PUBLIC vdbrecon::mesh
    PRIVATE nlohmann_json::nlohmann_json TBB::tbb Eigen3::Eigen nanoflann::nanoflann
            $<BUILD_INTERFACE:vdbrecon_warnings>)
if(MPI_CXX_FOUND)
    target_link_libraries(vdbrecon_engine PRIVATE MPI::MPI_CXX)
    target_compile_definitions(vdbrecon_engine PRIVATE VDBRECON_HAVE_MPI=1)
endif()
