find_package(GTest REQUIRED)
include(GoogleTest)

add_library(vdbrecon_test_support STATIC support/AnalyticGrids.cpp support/MalformedCases.cpp
    support/MeshCompare.cpp
    support/TestData.cpp)
target_include_directories(vdbrecon_test_support PUBLIC support)
target_link_libraries(vdbrecon_test_support PUBLIC vdbrecon::mesh PRIVATE vdbrecon_warnings)

# One executable per module; each source file holds the tests of one unit.
function(vdbrecon_add_suite name)
    cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
    add_executable(${name} ${ARG_SOURCES})
    target_link_libraries(${name} PRIVATE ${ARG_LIBS} vdbrecon_test_support GTest::gtest_main
        vdbrecon_warnings)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

vdbrecon_add_suite(vdbrecon_base_tests
    SOURCES base/AtomicFileTest.cpp base/InputFileTest.cpp base/PlyFormatTest.cpp
    LIBS vdbrecon::base)

# The splat's tests draw their clouds with the engine's test helpers (engine/Clouds.h).
vdbrecon_add_suite(vdbrecon_volume_tests
    SOURCES volume/SplatTest.cpp volume/VdbIoTest.cpp engine/Clouds.cpp
    LIBS vdbrecon::volume vdbrecon::engine TBB::tbb)

vdbrecon_add_suite(vdbrecon_mesh_tests
    SOURCES mesh/MarchingCubesTableTest.cpp mesh/MarchingCubesTest.cpp mesh/MeshCheckTest.cpp
            mesh/HullTest.cpp mesh/MeshIoTest.cpp mesh/PlanarPolygonTest.cpp
    LIBS vdbrecon::mesh TBB::tbb)

# Mirrors engine/src: one folder per stage.
vdbrecon_add_suite(vdbrecon_engine_tests
    SOURCES engine/Clouds.cpp engine/demo/DemoSceneTest.cpp engine/io/MalformedInputTest.cpp
            engine/io/PointCloudTest.cpp engine/io/PointReaderTest.cpp
            engine/normals/NormalsTest.cpp
            engine/pipeline/GeoreferenceTest.cpp engine/pipeline/ReconstructTest.cpp
            engine/render/RenderTest.cpp engine/segment/SegmentTest.cpp
            engine/tiles/TilesTest.cpp
    LIBS vdbrecon::engine TBB::tbb nlohmann_json::nlohmann_json PNG::PNG OpenEXR::OpenEXR)
target_include_directories(vdbrecon_engine_tests PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)

vdbrecon_add_suite(vdbrecon_cli_tests
    SOURCES cli/CliTest.cpp
    LIBS vdbrecon::engine)
target_compile_definitions(vdbrecon_cli_tests PRIVATE VDBRECON_EXE="$<TARGET_FILE:vdbrecon>"
    VDBRECON_MIMALLOC=$<BOOL:${VDBRECON_MIMALLOC}>)
add_dependencies(vdbrecon_cli_tests vdbrecon)

# Installs the project into a scratch prefix and builds a two-file consumer against it with
# find_package(vdbrecon).
add_test(NAME consumer_project
    COMMAND ${CMAKE_COMMAND}
        -DPROJECT_BINARY_DIR=${PROJECT_BINARY_DIR}
        -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
        -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
        -DGENERATOR=${CMAKE_GENERATOR}
        -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/RunConsumer.cmake)
set_tests_properties(consumer_project PROPERTIES LABELS "slow;install" TIMEOUT 600)

# Benchmark helpers: built with the tests, never run by ctest.
add_executable(vdbrecon_make_bench_data bench/MakeBenchData.cpp)
target_link_libraries(vdbrecon_make_bench_data PRIVATE vdbrecon_test_support vdbrecon::engine vdbrecon_warnings)
add_executable(vdbrecon_mc_bench bench/McBench.cpp)
target_link_libraries(vdbrecon_mc_bench PRIVATE vdbrecon::engine TBB::tbb vdbrecon_warnings)
add_executable(vdbrecon_splat_bench bench/SplatBench.cpp)
target_link_libraries(vdbrecon_splat_bench PRIVATE vdbrecon::engine TBB::tbb vdbrecon_warnings)

# Tiles over MPI ranks give the single-process files.
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
    add_test(NAME mpi_two_ranks_match_one_process
        COMMAND ${CMAKE_COMMAND}
            -DVDBRECON=$<TARGET_FILE:vdbrecon>
            -DMPIEXEC=${MPIEXEC_EXECUTABLE}
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/mpi
            -P ${CMAKE_CURRENT_SOURCE_DIR}/mpi/RunMpi.cmake)
    set_tests_properties(mpi_two_ranks_match_one_process PROPERTIES LABELS "mpi" TIMEOUT 300)
endif()
