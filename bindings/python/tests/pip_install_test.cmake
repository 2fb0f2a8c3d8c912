# `pip install ./bindings/python` offline: a venv with Debian's site packages (numpy, setuptools),
# no index, no build isolation; then import it against the build's library. Copies the package
# first so that setuptools' build/ and egg-info stay out of the source tree.
file(REMOVE_RECURSE ${WORK})
file(COPY ${SRC}/ DESTINATION ${WORK}/src PATTERN build EXCLUDE PATTERN *.egg-info EXCLUDE PATTERN __pycache__ EXCLUDE)
execute_process(COMMAND ${PYTHON} -c "import setuptools, numpy, venv, ensurepip" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
if(NOT rc EQUAL 0)
  message("SKIP: python3-setuptools, python3-numpy or python3-venv missing")
  message(FATAL_ERROR "SEMSAFE_SKIP")
endif()
execute_process(COMMAND ${PYTHON} -m venv --system-site-packages ${WORK}/venv RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "venv creation failed")
endif()
execute_process(COMMAND ${WORK}/venv/bin/python -m pip install --no-index --no-build-isolation ${WORK}/src
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "pip install failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E env SEMSAFE_LIBRARY=${LIB}
                ${WORK}/venv/bin/python -c "import semsafe, sys; assert 'site-packages' in semsafe.__file__, semsafe.__file__; print(semsafe.__version__)"
                WORKING_DIRECTORY ${WORK} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "import after install failed:\n${out}\n${err}")
endif()
message(STATUS "pip-installed semsafe ${out}")
