# Writes OUT (sph_version.hpp) with SPH_VERSION: VERSION (the project's) and, in a git checkout,
# `git describe` of SOURCE_DIR. Runs at every build; the header changes only with the version.
execute_process(COMMAND git -C "${SOURCE_DIR}" describe --always --dirty --tags
                OUTPUT_VARIABLE describe OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc)
set(version "${VERSION}")
if(rc EQUAL 0 AND NOT describe STREQUAL "")
  set(version "${VERSION} (${describe})")
endif()
file(CONFIGURE OUTPUT "${OUT}" CONTENT "#pragma once\n#define SPH_VERSION \"@version@\"\n" @ONLY)
