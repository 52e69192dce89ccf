# Build of stagesim's compiled parts: the MuJoCo engine plugins under stagesim/plugins/. They link the
# exact libmujoco of the pinned wheel (mujoco-core, a build requirement), found here without importing
# mujoco (importing it would run the mujoco.plugins entry points, stagesim's own included).
cmake_minimum_required(VERSION 3.20)
project(stagesim LANGUAGES CXX)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import importlib.util as u; print(list(u.find_spec('mujoco').submodule_search_locations)[0])"
  OUTPUT_VARIABLE MUJOCO_PACKAGE_DIR
  OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE MUJOCO_FOUND_RESULT)
if(NOT MUJOCO_FOUND_RESULT EQUAL 0 OR NOT EXISTS "${MUJOCO_PACKAGE_DIR}/include/mujoco/mujoco.h")
  message(FATAL_ERROR "mujoco-core 4.0.1 headers not found (got '${MUJOCO_PACKAGE_DIR}')")
endif()
message(STATUS "MuJoCo package directory: ${MUJOCO_PACKAGE_DIR}")

# The wheel ships only the versioned library libmujoco.so.<version>; the plugin ABI changes with every
# MuJoCo release, so the plugin links that exact soname and stagesim.plugins checks the version.
file(GLOB MUJOCO_LIBRARY "${MUJOCO_PACKAGE_DIR}/libmujoco.so.*")
list(LENGTH MUJOCO_LIBRARY MUJOCO_LIBRARY_COUNT)
if(NOT MUJOCO_LIBRARY_COUNT EQUAL 1)
  message(FATAL_ERROR "expected one libmujoco.so.<version> in ${MUJOCO_PACKAGE_DIR}, got '${MUJOCO_LIBRARY}'")
endif()
get_filename_component(MUJOCO_SONAME "${MUJOCO_LIBRARY}" NAME)
string(REPLACE "libmujoco.so." "" MUJOCO_VERSION "${MUJOCO_SONAME}")
message(STATUS "MuJoCo ${MUJOCO_VERSION}: ${MUJOCO_LIBRARY}")

add_library(mujoco::mujoco SHARED IMPORTED)
set_target_properties(mujoco::mujoco PROPERTIES
  IMPORTED_LOCATION "${MUJOCO_LIBRARY}"
  IMPORTED_SONAME "${MUJOCO_SONAME}"
  INTERFACE_INCLUDE_DIRECTORIES "${MUJOCO_PACKAGE_DIR}/include")

# One MuJoCo actuator plugin library: links the pinned wheel's libmujoco by its exact soname (there is
# no unversioned libmujoco.so in the wheel), exports no symbol (hidden visibility, static libstdc++ with
# --exclude-libs), and finds libmujoco at run time through RUNPATH $ORIGIN/../../mujoco: the library is
# installed in <site-packages>/stagesim/plugins/, two levels below <site-packages>/mujoco/
# (../shared/reference/mujoco-notes.md §2). Beside it, <target>.mujoco-version holds the MuJoCo version
# it was built against, read by stagesim.plugins to report a mismatch before loading the library.
function(stagesim_add_plugin target source)
  add_library(${target} SHARED ${source})
  target_link_libraries(${target} PRIVATE mujoco::mujoco)
  target_compile_features(${target} PRIVATE cxx_std_17)
  # The plumbing shared by the plugins (stagesim/plugins/common/config_reader.h).
  target_include_directories(${target} PRIVATE "${CMAKE_SOURCE_DIR}/stagesim/plugins")
  # -ffp-contract=off: no fused multiply-add, so every operation rounds as in the Python references
  # (stagesim/irc/law.py, stagesim/drive/hysteresis.py), bit for bit, whatever -march is used.
  target_compile_options(${target} PRIVATE -O2 -ffp-contract=off -fno-fast-math -Wall -Wextra)
  target_link_options(${target} PRIVATE
    -static-libstdc++ -static-libgcc -Wl,--exclude-libs,ALL -Wl,--no-undefined)
  set_target_properties(${target} PROPERTIES
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    # Build tree: the wheel directory itself; installed: relative to the library's own folder.
    BUILD_RPATH "${MUJOCO_PACKAGE_DIR}"
    INSTALL_RPATH "$ORIGIN/../../mujoco"
    SKIP_BUILD_RPATH OFF)
  install(TARGETS ${target} LIBRARY DESTINATION stagesim/plugins)
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/${target}.mujoco-version" "${MUJOCO_VERSION}\n")
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/${target}.mujoco-version" DESTINATION stagesim/plugins)
endfunction()

add_subdirectory(stagesim/plugins/irc)
add_subdirectory(stagesim/plugins/piezo)
add_subdirectory(stagesim/plugins/flexure)

# The bundled stages (the default one and its MJCF among them), so that a regular (non-editable) install
# finds them too: installed as stagesim/models/ inside the package (stagesim.bundled looks there after the
# source tree; stagesim.reproduce compares a design with the derived ones there).
file(GLOB STAGESIM_BUNDLED_STAGES "${CMAKE_CURRENT_SOURCE_DIR}/models/*.toml")
install(FILES ${STAGESIM_BUNDLED_STAGES} models/yong2009.xml DESTINATION stagesim/models)
