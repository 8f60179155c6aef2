# vdbrecon::engine — point clouds and their readers, the report, the demo scene (and, as the
# engine grows, normals, segmentation, tiling and the pipeline).
add_library(vdbrecon_engine
    src/DemoScene.cpp
    src/FileSummary.cpp
    src/LasPointReader.cpp
    src/Normals.cpp
    src/PcdPointReader.cpp
    src/PlyPointReader.cpp
    src/PointCloud.cpp
    src/PointCloudIo.cpp
    src/PointReader.cpp
    src/Reconstruct.cpp
    src/Report.cpp
    src/TextPointReader.cpp
    src/VolumeMeshing.cpp)
add_library(vdbrecon::engine ALIAS vdbrecon_engine)
set_target_properties(vdbrecon_engine PROPERTIES
    EXPORT_NAME engine
    OUTPUT_NAME vdbrecon_engine
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
target_include_directories(vdbrecon_engine PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(vdbrecon_engine PRIVATE VDBRECON_VERSION="${PROJECT_VERSION}")
target_link_libraries(vdbrecon_engine
    PUBLIC vdbrecon::mesh
    PRIVATE nlohmann_json::nlohmann_json TBB::tbb Eigen3::Eigen nanoflann::nanoflann
            $<BUILD_INTERFACE:vdbrecon_warnings>)

install(TARGETS vdbrecon_engine EXPORT vdbreconTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
