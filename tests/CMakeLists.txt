find_package(GTest REQUIRED)
include(GoogleTest)

add_library(vdbrecon_test_support STATIC support/AnalyticGrids.cpp support/MalformedCases.cpp
    support/MeshCompare.cpp
    support/TestData.cpp)
target_include_directories(vdbrecon_test_support PUBLIC support)
target_link_libraries(vdbrecon_test_support PUBLIC vdbrecon::mesh PRIVATE vdbrecon_warnings)
# The files other tools wrote (tests/data); the malformed LAZ cases are made from some.
target_compile_definitions(vdbrecon_test_support PUBLIC
    VDBRECON_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")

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
            base/RadixSortTest.cpp
    LIBS vdbrecon::base)

# The splat's tests draw their clouds with the engine's test helpers (engine/Clouds.h).
vdbrecon_add_suite(vdbrecon_volume_tests
    SOURCES volume/SplatTest.cpp volume/VdbIoTest.cpp engine/Clouds.cpp
    LIBS vdbrecon::volume vdbrecon::engine TBB::tbb Eigen3::Eigen)

vdbrecon_add_suite(vdbrecon_mesh_tests
    SOURCES mesh/GapClosingTest.cpp mesh/MarchingCubesExactTest.cpp mesh/MarchingCubesTableTest.cpp mesh/MarchingCubesTest.cpp
            mesh/MeshCheckTest.cpp
            mesh/HullTest.cpp mesh/MeshIoTest.cpp mesh/PlanarPolygonTest.cpp
            mesh/SimplifyTest.cpp mesh/TriangleGridTest.cpp
    LIBS vdbrecon::mesh TBB::tbb)
# The distance queries' tests reach the header-only internals of mesh/src (TriangleGrid.h).
target_include_directories(vdbrecon_mesh_tests PRIVATE ${PROJECT_SOURCE_DIR}/mesh/src)

# Mirrors engine/src: one folder per stage.
vdbrecon_add_suite(vdbrecon_engine_tests
    SOURCES engine/Clouds.cpp engine/demo/DemoSceneTest.cpp engine/io/MalformedInputTest.cpp
            engine/io/LazReaderTest.cpp engine/io/OtherToolsTest.cpp engine/io/PointCloudTest.cpp
            engine/io/PointReaderTest.cpp
            engine/normals/NormalsTest.cpp
            engine/pipeline/GeoreferenceTest.cpp engine/pipeline/ReconstructTest.cpp
            engine/render/RenderTest.cpp engine/segment/SegmentTest.cpp
            engine/tiles/TilesTest.cpp
    LIBS vdbrecon::engine TBB::tbb nlohmann_json::nlohmann_json PNG::PNG OpenEXR::OpenEXR
         Eigen3::Eigen)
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

# The fuzz targets (fuzz/, run by scripts/fuzz.sh in a clang build of their own) replayed with
# this build's compiler on the seed corpus and on every committed reproducer, so that a fixed
# finding stays fixed.
add_executable(vdbrecon_fuzz_seeds fuzz/MakeSeeds.cpp)
target_link_libraries(vdbrecon_fuzz_seeds PRIVATE vdbrecon_test_support vdbrecon_warnings)
set(fuzz_seeds ${CMAKE_CURRENT_BINARY_DIR}/fuzz-seeds)
add_test(NAME fuzz_seeds_written COMMAND vdbrecon_fuzz_seeds ${fuzz_seeds})
set_tests_properties(fuzz_seeds_written PROPERTIES FIXTURES_SETUP fuzz_seeds)
foreach(pair ply_points:PlyPoints text_points:TextPoints las_points:LasPoints
        pcd_points:PcdPoints ply_mesh:PlyMesh obj_mesh:ObjMesh stl_mesh:StlMesh)
    string(REPLACE ":" ";" pair ${pair})
    list(GET pair 0 name)
    list(GET pair 1 source)
    add_executable(vdbrecon_replay_${name} fuzz/${source}Fuzz.cpp fuzz/ReplayMain.cpp)
    target_link_libraries(vdbrecon_replay_${name} PRIVATE vdbrecon::engine vdbrecon::mesh
        vdbrecon_warnings)
    set(inputs ${fuzz_seeds}/${name})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions/${name})
        list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions/${name})
    endif()
    add_test(NAME fuzz_replay_${name} COMMAND vdbrecon_replay_${name} ${inputs})
    set_tests_properties(fuzz_replay_${name} PROPERTIES FIXTURES_REQUIRED fuzz_seeds
        LABELS fuzz)
endforeach()

# Benchmark helpers: built with the tests, never run by ctest.
option(VDBRECON_BUILD_BENCHMARKS "Build the benchmark helpers of scripts/bench.sh" ON)
if(VDBRECON_BUILD_BENCHMARKS)
    add_executable(vdbrecon_make_bench_data bench/MakeBenchData.cpp)
    target_link_libraries(vdbrecon_make_bench_data PRIVATE vdbrecon_test_support
        vdbrecon::engine vdbrecon_warnings)
    add_executable(vdbrecon_mc_bench bench/McBench.cpp)
    target_link_libraries(vdbrecon_mc_bench PRIVATE vdbrecon::engine TBB::tbb vdbrecon_warnings)
    add_executable(vdbrecon_laz_bench bench/LazBench.cpp)
    target_link_libraries(vdbrecon_laz_bench PRIVATE vdbrecon_test_support vdbrecon::engine
        TBB::tbb vdbrecon_warnings)
    target_include_directories(vdbrecon_laz_bench PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)
    add_executable(vdbrecon_splat_bench bench/SplatBench.cpp)
    target_link_libraries(vdbrecon_splat_bench PRIVATE vdbrecon::engine TBB::tbb
        vdbrecon_warnings)
endif()

# Tiles over MPI ranks give the single-process files, every worker makes tiles, and a killed
# worker fails the run cleanly (mpi/RunMpi.sh). Where MPI was asked for but not found, the
# test is still there, and fails saying so.
if(VDBRECON_MPI)
    if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
        add_test(NAME mpi_three_ranks
            COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/RunMpi.sh $<TARGET_FILE:vdbrecon>
                    ${MPIEXEC_EXECUTABLE} ${CMAKE_CURRENT_BINARY_DIR}/mpi)
    else()
        add_test(NAME mpi_three_ranks COMMAND sh -c "echo 'MPI was asked for \
(VDBRECON_MPI=ON) but not found: install libopenmpi-dev and openmpi-bin \
(scripts/install-deps.sh), or configure with -DVDBRECON_MPI=OFF' >&2; exit 1")
    endif()
    set_tests_properties(mpi_three_ranks PROPERTIES LABELS "mpi" TIMEOUT 300)
endif()
