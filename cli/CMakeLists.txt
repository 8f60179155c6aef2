# The `vdbrecon` executable: option tables, report rendering, error-to-exit-code mapping.
add_executable(vdbrecon
    main.cpp
    CheckCommand.cpp
    ConvertCommand.cpp
    DemoCommand.cpp
    InfoCommand.cpp
    MeshCommand.cpp
    Output.cpp
    ReconstructCommand.cpp
    RenderCommand.cpp
    SegmentCommand.cpp)
target_compile_definitions(vdbrecon PRIVATE VDBRECON_VERSION="${PROJECT_VERSION}")
target_link_libraries(vdbrecon PRIVATE vdbrecon::engine CLI11::CLI11 nlohmann_json::nlohmann_json vdbrecon_warnings)
# The executable's heap: mimalloc, chosen on measurement (docs/benchmarks.md, "The heap").
# Linked into the executable only: the libraries leave the choice to their users.
if(VDBRECON_MIMALLOC)
    find_package(mimalloc 2 REQUIRED)
    target_link_libraries(vdbrecon PRIVATE mimalloc)
    target_compile_definitions(vdbrecon PRIVATE VDBRECON_MIMALLOC=1)
endif()
install(TARGETS vdbrecon EXPORT vdbreconTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
