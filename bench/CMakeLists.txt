find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(bench_particles_micro micro_particles.cpp)
  target_link_libraries(bench_particles_micro PRIVATE spatia_particles spatia_scenes benchmark::benchmark spatia_warnings)
else()
  message(STATUS "Google Benchmark not found: micro benchmarks skipped")
endif()

# Alternating A/B of the grid's vector kernels against their references (no dependencies).
add_executable(bench_ab_substep ab_substep.cpp)
target_link_libraries(bench_ab_substep PRIVATE spatia_particles spatia_scenes spatia_warnings)

if(SPATIA_BUILD_ISO)
  add_executable(bench_iso iso_bench.cpp)
  target_link_libraries(bench_iso PRIVATE spatia_iso ${SPATIA_NIFTI2_LIB} ${SPATIA_ZNZ_LIB} ZLIB::ZLIB spatia_warnings)
  target_include_directories(bench_iso PRIVATE ${SPATIA_NIFTI_INCLUDE})
  add_executable(bench_iso_load_cold iso_load_cold.cpp)
  target_link_libraries(bench_iso_load_cold PRIVATE spatia_iso ${SPATIA_NIFTI2_LIB} ${SPATIA_ZNZ_LIB} ZLIB::ZLIB spatia_warnings)
  target_include_directories(bench_iso_load_cold PRIVATE ${SPATIA_NIFTI_INCLUDE})
endif()

# The study's list-of-cells grid on this machine (the baseline of issue 2's CPU target).
add_executable(bench_study_grid study_grid.cpp)
target_link_libraries(bench_study_grid PRIVATE spatia_particles spatia_scenes spatia_warnings)
