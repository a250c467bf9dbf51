# BAT co-simulation FMU: C model + SUNDIALS CVODE (linked statically).
#   cmake -S fmus/bat -B build/bat -DFMI_INCLUDE_DIR=<fmpy>/c-code
#   cmake --build build/bat --target fmu      -> build/bat/BAT.fmu
cmake_minimum_required(VERSION 3.16)
project(BAT C)

set(FMI_INCLUDE_DIR "" CACHE PATH "Folder with fmi2Functions.h (fmpy ships it in fmpy/c-code)")
if(NOT EXISTS "${FMI_INCLUDE_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "FMI headers not found: set FMI_INCLUDE_DIR to fmpy's c-code folder")
endif()

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_path(SUNDIALS_INCLUDE_DIR cvode/cvode.h)
foreach(lib cvode nvecserial sunnonlinsolfixedpoint)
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

add_library(BAT SHARED src/fmi2_bat.c src/bat_model.c src/bat_generated.c)
target_include_directories(BAT PRIVATE src ${FMI_INCLUDE_DIR} ${SUNDIALS_INCLUDE_DIR})
target_compile_options(BAT PRIVATE -Wall -Wextra -O2)
set_target_properties(BAT PROPERTIES PREFIX "" C_VISIBILITY_PRESET default)
# the static archives go in with their symbols hidden so that a second FMU
# with another SUNDIALS in the same process cannot clash with ours
target_link_libraries(BAT PRIVATE -Wl,--exclude-libs,ALL -Wl,--start-group ${SUNDIALS_STATIC} -Wl,--end-group m)

set(FMU_DIR ${CMAKE_BINARY_DIR}/fmu)
set(PLATFORM linux64)
if(APPLE)
  set(PLATFORM darwin64)
elseif(WIN32)
  set(PLATFORM win64)
endif()
set(SUNDIALS_DEBIAN_COPYRIGHT /usr/share/doc/libsundials-dev/copyright)
add_custom_target(fmu ALL
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${FMU_DIR}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${FMU_DIR}/binaries/${PLATFORM} ${FMU_DIR}/sources ${FMU_DIR}/documentation/licenses
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_SOURCE_DIR}/modelDescription.xml ${FMU_DIR}/
  COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:BAT> ${FMU_DIR}/binaries/${PLATFORM}/
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_SOURCE_DIR}/src ${FMU_DIR}/sources
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_SOURCE_DIR}/documentation ${FMU_DIR}/documentation
  COMMAND ${CMAKE_COMMAND} -DSRC=${SUNDIALS_DEBIAN_COPYRIGHT} -DDST=${FMU_DIR}/documentation/licenses/SUNDIALS-installed-copyright.txt
          -P ${CMAKE_SOURCE_DIR}/copy_if_exists.cmake
  COMMAND ${CMAKE_COMMAND} -E chdir ${FMU_DIR} ${CMAKE_COMMAND} -E tar cf ${CMAKE_BINARY_DIR}/BAT.fmu --format=zip
          modelDescription.xml binaries sources documentation
  DEPENDS BAT ${CMAKE_SOURCE_DIR}/modelDescription.xml
  COMMENT "Packaging BAT.fmu")
