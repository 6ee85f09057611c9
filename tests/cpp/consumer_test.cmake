# ctest script: install hp6glue into PREFIX, build examples/cpp-consumer against it, run it.
file(REMOVE_RECURSE "${PREFIX}" "${PREFIX}-moved" "${CONSUMER_BUILD}")
execute_process(COMMAND ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${PREFIX}" --component dev
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
# Relocatable: move the installed tree and use it from its new place.
file(RENAME "${PREFIX}" "${PREFIX}-moved")
set(PREFIX "${PREFIX}-moved")
execute_process(COMMAND ${CMAKE_COMMAND} -S "${CONSUMER_SRC}" -B "${CONSUMER_BUILD}" -G "${GENERATOR}"
                        -DCMAKE_MAKE_PROGRAM=${MAKE_PROGRAM} -DCMAKE_PREFIX_PATH=${PREFIX}
                        -DCMAKE_BUILD_TYPE=Release
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "configuring the consumer failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build "${CONSUMER_BUILD}" RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "building the consumer failed (${rc})")
endif()
file(GLOB libdirs "${PREFIX}/lib*" "${PREFIX}/lib/*-linux-gnu")
string(REPLACE ";" ":" ldpath "${libdirs}")
execute_process(COMMAND ${CMAKE_COMMAND} -E env "LD_LIBRARY_PATH=${ldpath}" "${CONSUMER_BUILD}/hp6glue_consumer"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "consumer output:\n${out}${err}")
if(rc)
  message(FATAL_ERROR "the consumer failed (${rc})")
endif()
if(NOT out MATCHES "T_E_S ok")
  message(FATAL_ERROR "the consumer did not print its check line")
endif()
