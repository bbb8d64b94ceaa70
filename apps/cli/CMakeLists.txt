# Debian's packages give CMake targets; machines with only the headers (the GPU device
# machine, see ../shared/tools/device-deps) get header-only stand-ins found by path.
find_package(CLI11 QUIET)
if(NOT CLI11_FOUND)
  find_path(SPATIA_CLI11_INCLUDE CLI/CLI.hpp REQUIRED)
  add_library(spatia_cli11 INTERFACE)
  target_include_directories(spatia_cli11 INTERFACE ${SPATIA_CLI11_INCLUDE})
  add_library(CLI11::CLI11 ALIAS spatia_cli11)
endif()
find_package(nlohmann_json QUIET)
if(NOT nlohmann_json_FOUND)
  find_path(SPATIA_JSON_INCLUDE nlohmann/json.hpp REQUIRED)
  add_library(spatia_json INTERFACE)
  target_include_directories(spatia_json INTERFACE ${SPATIA_JSON_INCLUDE})
  add_library(nlohmann_json::nlohmann_json ALIAS spatia_json)
endif()
add_executable(spatia
  main.cpp
  particles.cpp
  particles_pairs.cpp
  particles_bench.cpp
  particles_run.cpp)
target_link_libraries(spatia PRIVATE spatia_particles spatia_scenes fmt::fmt CLI11::CLI11
  nlohmann_json::nlohmann_json spatia_warnings)
target_compile_definitions(spatia PRIVATE SPATIA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
