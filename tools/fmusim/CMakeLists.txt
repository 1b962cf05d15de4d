# Builds fmusim, the Reference FMUs' command-line simulator, from its source (FMUSIM_SOURCE: a
# checkout of modelica/Reference-FMUs at v0.0.39) against Debian's libraries. Its own
# CMakeLists.txt expects zlib, libxml2 and CVODE built by build/*.py from downloaded sources;
# here they are Debian's: libminizip-dev replaces zlib's contrib/minizip sources, and
# libsundials-dev is SUNDIALS 6, whose SUNContext_Create takes NULL where 7 takes SUN_COMM_NULL.
# Used by scripts/fmusim (which caches the build).
cmake_minimum_required(VERSION 3.17)
project(fmusim C)

if(NOT FMUSIM_SOURCE)
  message(FATAL_ERROR "set FMUSIM_SOURCE to a Reference-FMUs checkout")
endif()
set(S ${FMUSIM_SOURCE})

add_executable(fmusim
  ${S}/src/FMI.c ${S}/src/FMI1.c ${S}/src/FMI2.c ${S}/src/FMI3.c
  ${S}/src/structured_variable_name.yy.c ${S}/src/structured_variable_name.tab.c
  ${S}/fmusim/csv.c ${S}/fmusim/FMIUtil.c ${S}/fmusim/FMIEuler.c ${S}/fmusim/FMICVode.c
  ${S}/fmusim/FMIModelDescription.c ${S}/fmusim/FMIBuildDescription.c
  ${S}/fmusim/FMIRecorder.c ${S}/fmusim/FMIZip.c ${S}/fmusim/FMISimulation.c
  ${S}/fmusim/FMIStaticInput.c
  ${S}/fmusim/FMI1CSSimulation.c ${S}/fmusim/FMI1MESimulation.c
  ${S}/fmusim/FMI2CSSimulation.c ${S}/fmusim/FMI2MESimulation.c
  ${S}/fmusim/FMI3CSSimulation.c ${S}/fmusim/FMI3MESimulation.c
  ${S}/fmusim/fmusim.c ${S}/fmusim/miniunzip.c
)
target_include_directories(fmusim PRIVATE ${S}/fmusim ${S}/include /usr/include/libxml2 /usr/include/minizip)
target_compile_definitions(fmusim PRIVATE FMUSIM_VERSION="${FMUSIM_VERSION}" SUN_COMM_NULL=NULL)
target_link_libraries(fmusim xml2 minizip z sundials_cvode sundials_nvecserial ${CMAKE_DL_LIBS} m)
