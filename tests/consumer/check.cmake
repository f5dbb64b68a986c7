# Installs the build tree into a scratch prefix and builds tests/consumer against it.
file(REMOVE_RECURSE ${WORK_DIR})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BINARY_DIR} --prefix ${WORK_DIR}/prefix
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "install failed: ${rc}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/consumer -B ${WORK_DIR}/build
                        -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix -DCMAKE_BUILD_TYPE=Release RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "configuring the consumer failed: ${rc}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR}/build RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "building the consumer failed: ${rc}")
endif()
# Without ELEMENTAL_HOME the consumer must find the prompts and configs under the scratch prefix
# it was installed to (not the default prefix, not the source tree).
execute_process(COMMAND ${CMAKE_COMMAND} -E env --unset=ELEMENTAL_HOME ${WORK_DIR}/build/consumer
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "consumer said: ${out}")
if(rc OR NOT out MATCHES "cartpole obs_dim=4")
  message(FATAL_ERROR "the consumer did not run as expected: ${rc} ${out} ${err}")
endif()
if(NOT out MATCHES "data ${WORK_DIR}/prefix/share/elemental system prompt [1-9]")
  message(FATAL_ERROR "the consumer did not read the installed prompts: ${out}")
endif()
if(NOT out MATCHES "cartpole config found")
  message(FATAL_ERROR "the consumer did not find the installed task config: ${out}")
endif()
