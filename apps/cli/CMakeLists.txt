add_executable(spatia
  main.cpp
  particles.cpp
  particles_pairs.cpp
  particles_bench.cpp
  particles_run.cpp
  view.cpp)
target_link_libraries(spatia PRIVATE spatia_particles spatia_scenes fmt::fmt CLI11::CLI11
  nlohmann_json::nlohmann_json spatia_warnings)
target_compile_definitions(spatia PRIVATE SPATIA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(SPATIA_BUILD_VIEWER)
  target_link_libraries(spatia PRIVATE spatia_viewer spatia_imgui_backends)
endif()
if(SPATIA_BUILD_ISO)
  target_sources(spatia PRIVATE iso.cpp)
  target_link_libraries(spatia PRIVATE spatia_iso)
  target_compile_definitions(spatia PRIVATE SPATIA_HAVE_ISO)
endif()
