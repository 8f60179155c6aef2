# The fuzz build (-DVDBRECON_FUZZ=ON, clang): the readers and what they stand on, compiled
# with libFuzzer's coverage, AddressSanitizer and UndefinedBehaviorSanitizer, and one
# executable per target. Nothing here needs OpenVDB, so the build takes a minute, not the
# project's full build. scripts/fuzz.sh configures, builds and runs it.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VDBRECON_FUZZ needs clang (libFuzzer): configure with "
                        "-DCMAKE_CXX_COMPILER=clang++")
endif()
find_package(TBB REQUIRED)

set(VDBRECON_SANITIZERS "address,undefined" CACHE STRING "Sanitizers of the fuzz build")
set(sanitize -fsanitize=${VDBRECON_SANITIZERS} -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)

set(root ${PROJECT_SOURCE_DIR})
add_library(vdbrecon_fuzz_readers STATIC
    ${root}/volume/base/src/AtomicFile.cpp
    ${root}/volume/base/src/InputFile.cpp
    ${root}/volume/base/src/Memory.cpp
    ${root}/volume/base/src/PlyFormat.cpp
    ${root}/engine/src/io/LasPointReader.cpp
    ${root}/engine/src/io/LazDecoder.cpp
    ${root}/engine/src/io/LazLayered.cpp
    ${root}/engine/src/io/PcdPointReader.cpp
    ${root}/engine/src/io/PlyPointReader.cpp
    ${root}/engine/src/io/PointReader.cpp
    ${root}/engine/src/io/TextPointReader.cpp
    ${root}/mesh/src/MeshIo.cpp
    ${root}/mesh/src/MeshReaders.cpp
    ${root}/mesh/src/MeshStreams.cpp
    ${root}/tests/support/MalformedCases.cpp
    ${root}/tests/support/TestData.cpp)
target_include_directories(vdbrecon_fuzz_readers PUBLIC
    ${root}/volume/base/include ${root}/engine/include ${root}/mesh/include
    ${root}/engine/src ${root}/tests/support)
target_compile_options(vdbrecon_fuzz_readers PUBLIC ${sanitize} -fsanitize=fuzzer-no-link)
target_link_options(vdbrecon_fuzz_readers PUBLIC -fsanitize=${VDBRECON_SANITIZERS})
target_link_libraries(vdbrecon_fuzz_readers PUBLIC TBB::tbb)
target_compile_definitions(vdbrecon_fuzz_readers PUBLIC
    VDBRECON_TEST_DATA="${root}/tests/data")
target_compile_definitions(vdbrecon_fuzz_readers PRIVATE VDBRECON_VERSION="${PROJECT_VERSION}")

add_executable(vdbrecon_fuzz_seeds MakeSeeds.cpp)
target_link_libraries(vdbrecon_fuzz_seeds PRIVATE vdbrecon_fuzz_readers)

# fuzz_<name> from <Source>Fuzz.cpp; the names are the corpus folders of scripts/fuzz.sh.
set(VDBRECON_FUZZ_TARGETS ply_points:PlyPoints text_points:TextPoints las_points:LasPoints
    laz_points:LazPoints pcd_points:PcdPoints ply_mesh:PlyMesh obj_mesh:ObjMesh stl_mesh:StlMesh)
foreach(pair ${VDBRECON_FUZZ_TARGETS})
    string(REPLACE ":" ";" pair ${pair})
    list(GET pair 0 name)
    list(GET pair 1 source)
    add_executable(fuzz_${name} ${source}Fuzz.cpp)
    target_link_libraries(fuzz_${name} PRIVATE vdbrecon_fuzz_readers)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
