# BAT co-simulation FMU: C model + SUNDIALS CVODE (linked statically),
# as FMI 2.0 (BAT.fmu) and FMI 3.0 (BAT3.fmu) builds of the same sources.
#   cmake -S fmus/bat -B build/bat -DFMI_INCLUDE_DIR=<fmpy>/c-code
#   cmake --build build/bat --target fmu      -> build/bat/BAT.fmu   (FMI 2.0)
#   cmake --build build/bat --target fmu3     -> build/bat/BAT3.fmu  (FMI 3.0)
cmake_minimum_required(VERSION 3.16)
project(BAT C)

set(FMI_INCLUDE_DIR "" CACHE PATH "Folder with fmi2Functions.h and fmi3Functions.h (fmpy ships them in fmpy/c-code)")
if(NOT EXISTS "${FMI_INCLUDE_DIR}/fmi2Functions.h" OR NOT EXISTS "${FMI_INCLUDE_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "FMI headers not found: set FMI_INCLUDE_DIR to fmpy's c-code folder")
endif()

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_path(SUNDIALS_INCLUDE_DIR cvode/cvode.h)
foreach(lib cvode nvecserial sunlinsoldense sunmatrixdense)
  find_library(SUNDIALS_${lib}_STATIC NAMES libsundials_${lib}.a)
  if(NOT SUNDIALS_${lib}_STATIC OR NOT SUNDIALS_INCLUDE_DIR)
    message(FATAL_ERROR "SUNDIALS static library libsundials_${lib}.a not found "
                        "(Debian: apt-get install libsundials-dev)")
  endif()
  list(APPEND SUNDIALS_STATIC ${SUNDIALS_${lib}_STATIC})
endforeach()
# generic (SUNContext etc.) exists as its own archive from SUNDIALS 6 on
find_library(SUNDIALS_generic_STATIC NAMES libsundials_generic.a)
if(SUNDIALS_generic_STATIC)
  list(APPEND SUNDIALS_STATIC ${SUNDIALS_generic_STATIC})
endif()

# the model and the CVODE engine, shared by both FMI interfaces; hidden, so
# that the FMI 2.0 and FMI 3.0 binaries loaded in one process cannot clash
add_library(bat_core OBJECT src/bat_solver.c src/bat_model.c src/bat_generated.c)
target_include_directories(bat_core PRIVATE src ${SUNDIALS_INCLUDE_DIR})
# -O3 unrolls the fixed-size loops of the Lagrange assembly and the 6x6 LU
# (no -ffast-math and no FMA: the same results as -O2, bit for bit)
target_compile_options(bat_core PRIVATE -Wall -Wextra -O3)
set_target_properties(bat_core PROPERTIES POSITION_INDEPENDENT_CODE ON C_VISIBILITY_PRESET hidden)

# the static archives go in with their symbols hidden so that a second FMU
# with another SUNDIALS in the same process cannot clash with ours
foreach(target BAT BAT3)
  if(target STREQUAL "BAT")
    add_library(${target} SHARED src/fmi2_bat.c $<TARGET_OBJECTS:bat_core>)
  else()
    add_library(${target} SHARED src/fmi3_bat.c $<TARGET_OBJECTS:bat_core>)
  endif()
  target_include_directories(${target} PRIVATE src ${FMI_INCLUDE_DIR} ${SUNDIALS_INCLUDE_DIR})
  target_compile_options(${target} PRIVATE -Wall -Wextra -O2)
  set_target_properties(${target} PROPERTIES PREFIX "" C_VISIBILITY_PRESET default)
  target_link_libraries(${target} PRIVATE -Wl,--exclude-libs,ALL -Wl,--start-group ${SUNDIALS_STATIC} -Wl,--end-group m)
endforeach()
# both binaries are BAT.so (modelIdentifier BAT): the FMI 3.0 one in its own folder
set_target_properties(BAT3 PROPERTIES OUTPUT_NAME BAT LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fmi3)

set(PLATFORM linux64)
set(PLATFORM3 x86_64-linux)  # FMI 3.0 platform tuple
if(APPLE)
  set(PLATFORM darwin64)
  set(PLATFORM3 x86_64-darwin)
elseif(WIN32)
  set(PLATFORM win64)
  set(PLATFORM3 x86_64-windows)
endif()
set(SUNDIALS_DEBIAN_COPYRIGHT /usr/share/doc/libsundials-dev/copyright)

# the sources each FMU ships: the shared model and engine, and its own FMI interface
set(CORE_SOURCES src/bat_solver.c src/bat_solver.h src/bat_model.c src/bat_model.h
                 src/bat_generated.c src/bat_generated.h src/bat_variables.h)
list(TRANSFORM CORE_SOURCES PREPEND ${CMAKE_SOURCE_DIR}/)

# fmu_package(<target> <FMU file> <modelDescription> <library target> <platform folder> <interface source>)
function(fmu_package target fmu_name model_description library platform interface)
  set(dir ${CMAKE_BINARY_DIR}/${target}_staging)
  add_custom_target(${target} ALL
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${dir}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${dir}/binaries/${platform} ${dir}/sources ${dir}/documentation/licenses
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_SOURCE_DIR}/${model_description} ${dir}/modelDescription.xml
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:${library}> ${dir}/binaries/${platform}/
    COMMAND ${CMAKE_COMMAND} -E copy ${CORE_SOURCES} ${CMAKE_SOURCE_DIR}/${interface} ${dir}/sources/
    COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_SOURCE_DIR}/documentation ${dir}/documentation
    COMMAND ${CMAKE_COMMAND} -DSRC=${SUNDIALS_DEBIAN_COPYRIGHT} -DDST=${dir}/documentation/licenses/SUNDIALS-installed-copyright.txt
            -P ${CMAKE_SOURCE_DIR}/copy_if_exists.cmake
    COMMAND ${CMAKE_COMMAND} -E chdir ${dir} ${CMAKE_COMMAND} -E tar cf ${CMAKE_BINARY_DIR}/${fmu_name} --format=zip
            modelDescription.xml binaries sources documentation
    DEPENDS ${library} ${CMAKE_SOURCE_DIR}/${model_description}
    COMMENT "Packaging ${fmu_name}")
endfunction()

fmu_package(fmu BAT.fmu modelDescription.xml BAT ${PLATFORM} src/fmi2_bat.c)
fmu_package(fmu3 BAT3.fmu modelDescription3.xml BAT3 ${PLATFORM3} src/fmi3_bat.c)
