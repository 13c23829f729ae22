# CTest: installs the build tree into a scratch prefix, builds tests/install/consumer
# against it with find_package(boldcast), runs it on Colin27 (ch2.nii.gz), and runs the
# installed `boldcast info` on the .bcv it wrote. Arguments: -DBUILD_DIR -DSOURCE_DIR
# -DSCRATCH -DNIFTI -DVERSION.
file(REMOVE_RECURSE ${SCRATCH})
function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

run("cmake --install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${SCRATCH}/prefix)
foreach(f bin/boldcast include/boldcast/bcv.h include/boldcast/version.h lib/cmake/boldcast/boldcastConfig.cmake)
  if(NOT EXISTS ${SCRATCH}/prefix/${f})
    message(FATAL_ERROR "the install tree has no ${f}")
  endif()
endforeach()
if(EXISTS ${SCRATCH}/prefix/include/boldcast/vdb_io.h)
  message(FATAL_ERROR "the install tree has the OpenVDB header vdb_io.h, whose library is not installed")
endif()
# Ninja, as ./run installs it (make may be absent on a minimal machine).
run("configuring the consumer" ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/install/consumer -B ${SCRATCH}/build -G Ninja
    -DCMAKE_PREFIX_PATH=${SCRATCH}/prefix -DCMAKE_BUILD_TYPE=Release)
run("building the consumer" ${CMAKE_COMMAND} --build ${SCRATCH}/build)
run("the consumer" ${SCRATCH}/build/consumer ${NIFTI} ${SCRATCH}/ch2.bcv)
string(STRIP "${out}" line)
set(expected "boldcast ${VERSION}: nifti 181x217x181, bcv 181x217x181, steps 0, max difference within one quantization step")
if(NOT line STREQUAL expected)
  message(FATAL_ERROR "the consumer printed\n  ${line}\nexpected\n  ${expected}")
endif()
run("the installed boldcast info" ${SCRATCH}/prefix/bin/boldcast info ${SCRATCH}/ch2.bcv)
if(NOT out MATCHES "181")
  message(FATAL_ERROR "boldcast info of the consumer's .bcv does not show its dims:\n${out}")
endif()
message(STATUS "${line}")
file(REMOVE_RECURSE ${SCRATCH})
