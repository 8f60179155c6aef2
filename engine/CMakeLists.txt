# vdbrecon::engine — point clouds to surfaces, by stage: io/ (point files), normals/ (PCA
# normals, orientation, clean-up), segment/ (planar clusters), pipeline/ (the reconstruction
# and its report), tiles/ (tiled and MPI runs), render/ (preview pictures), demo/ (the
# embedded sample).
vdbrecon_add_module(engine SOURCES
    src/demo/DemoScene.cpp
    src/io/FileSummary.cpp
    src/io/LasPointReader.cpp
    src/io/LazDecoder.cpp
    src/io/LazLayered.cpp
    src/io/PcdPointReader.cpp
    src/io/PlyPointReader.cpp
    src/io/PointCloud.cpp
    src/io/PointCloudIo.cpp
    src/io/PointReader.cpp
    src/io/TextPointReader.cpp
    src/normals/Cleanup.cpp
    src/normals/Normals.cpp
    src/normals/Orient.cpp
    src/pipeline/Reconstruct.cpp
    src/pipeline/Report.cpp
    src/pipeline/Settings.cpp
    src/pipeline/VolumeMeshing.cpp
    src/render/Preview.cpp
    src/render/Render.cpp
    src/segment/Segment.cpp
    src/segment/SegmentFiles.cpp
    src/tiles/TileFiles.cpp
    src/tiles/TileMake.cpp
    src/tiles/TileMerge.cpp
    src/tiles/TileMpi.cpp
    src/tiles/TilePlan.cpp
    src/tiles/Tiles.cpp)
target_include_directories(vdbrecon_engine PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# The neighbour search is also built for AVX2 and AVX-512 at run time: without contraction
# into fused multiply-adds each build computes the distances alike, so the lists do not
# depend on the CPU.
set_source_files_properties(src/normals/Normals.cpp PROPERTIES
    COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>")
target_link_libraries(vdbrecon_engine
    PUBLIC vdbrecon::mesh
    PRIVATE nlohmann_json::nlohmann_json TBB::tbb Eigen3::Eigen nanoflann::nanoflann
            $<BUILD_INTERFACE:vdbrecon_warnings>)
if(MPI_CXX_FOUND)
    target_link_libraries(vdbrecon_engine PRIVATE MPI::MPI_CXX)
    target_compile_definitions(vdbrecon_engine PRIVATE VDBRECON_HAVE_MPI=1)
endif()
