# Installs the drtr build in DRTR_BINARY_DIR into a scratch prefix, then configures, builds and
# runs tests/consumer against it with find_package(drtr REQUIRED): what a user's project does.
foreach(var DRTR_BINARY_DIR CONSUMER_SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_consumer.cmake needs -D${var}=...")
  endif()
endforeach()

file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}")
  endif()
endfunction()

run(${CMAKE_COMMAND} --install "${DRTR_BINARY_DIR}" --prefix "${prefix}")
foreach(f include/drtr/drtr.hpp share/cmake/drtr/drtrConfig.cmake
          share/cmake/drtr/drtrConfigVersion.cmake share/cmake/drtr/drtrTargets.cmake)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "install did not produce ${f}")
  endif()
endforeach()

set(compiler_arg "")
if(DEFINED CMAKE_CXX_COMPILER)
  set(compiler_arg "-DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}")
endif()
# The same generator and build tool as the drtr build: a machine may have ninja but no make.
set(generator_args "")
if(DEFINED CONSUMER_GENERATOR AND NOT CONSUMER_GENERATOR STREQUAL "")
  list(APPEND generator_args -G "${CONSUMER_GENERATOR}")
endif()
if(DEFINED CONSUMER_MAKE_PROGRAM AND NOT CONSUMER_MAKE_PROGRAM STREQUAL "")
  list(APPEND generator_args "-DCMAKE_MAKE_PROGRAM=${CONSUMER_MAKE_PROGRAM}")
endif()
run(${CMAKE_COMMAND} -S "${CONSUMER_SOURCE_DIR}" -B "${WORK_DIR}/build" ${generator_args}
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release ${compiler_arg})
run(${CMAKE_COMMAND} --build "${WORK_DIR}/build")
run("${WORK_DIR}/build/drtr_consumer")
