# ctest label "mpi": a tiled reconstruction over 2 MPI ranks (oversubscribed on one machine)
# must write the same bytes as the single-process run. Arguments: VDBRECON, MPIEXEC, WORK_DIR.
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
# Open MPI refuses root unless told; CI containers run as root.
set(ENV{OMPI_ALLOW_RUN_AS_ROOT} 1)
set(ENV{OMPI_ALLOW_RUN_AS_ROOT_CONFIRM} 1)

function(run)
    execute_process(COMMAND ${ARGN} RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
    if(NOT code EQUAL 0)
        message(FATAL_ERROR "failed (${code}): ${ARGN}\n${out}\n${err}")
    endif()
endfunction()

run("${VDBRECON}" demo --city 80000 --no-preview -o "${WORK_DIR}/city.ply")
set(common reconstruct "${WORK_DIR}/city.ply" --tile-size 20 --voxel 0.2 --threads 1)
run("${VDBRECON}" ${common} -o "${WORK_DIR}/one.ply" --vdb "${WORK_DIR}/one.vdb")
run("${MPIEXEC}" -np 2 --oversubscribe "${VDBRECON}" ${common} -o "${WORK_DIR}/two.ply" --vdb "${WORK_DIR}/two.vdb")
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files "${WORK_DIR}/one.ply" "${WORK_DIR}/two.ply"
    RESULT_VARIABLE differ)
if(differ)
    message(FATAL_ERROR "2 ranks wrote another mesh than 1 process")
endif()
# A .vdb file carries a fresh UUID (36 characters at byte 21); everything else must match.
foreach(run one two)
    file(READ "${WORK_DIR}/${run}.vdb" head_${run} LIMIT 21 HEX)
    file(READ "${WORK_DIR}/${run}.vdb" body_${run} OFFSET 57 HEX)
endforeach()
if(NOT head_one STREQUAL head_two OR NOT body_one STREQUAL body_two)
    message(FATAL_ERROR "2 ranks wrote another .vdb than 1 process")
endif()
