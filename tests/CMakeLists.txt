find_package(GTest QUIET)
if(NOT GTest_FOUND)
  if(SPATIA_GTEST_SOURCE_DIR)
    set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
    add_subdirectory(${SPATIA_GTEST_SOURCE_DIR} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
    if(NOT TARGET GTest::gtest_main)  # googletest >= 1.11 defines these itself
      add_library(GTest::gtest_main ALIAS gtest_main)
      add_library(GTest::gmock ALIAS gmock)
    endif()
  else()
    message(FATAL_ERROR "GoogleTest not found: install googletest/libgtest-dev or set SPATIA_GTEST_SOURCE_DIR")
  endif()
endif()
include(GoogleTest)

# One executable per area; `threads` in a test's name marks what TSan runs.
function(spatia_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE spatia_particles spatia_scenes fmt::fmt GTest::gtest_main GTest::gmock spatia_warnings)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

spatia_test(test_core core/test_thread_pool.cpp)
spatia_test(test_particles_csv particles/test_csv.cpp)
spatia_test(test_particles_pairs particles/test_pairs.cpp)
spatia_test(test_particles_world particles/test_world.cpp)
spatia_test(test_particles_gpu particles/test_gpu.cpp)

if(SPATIA_BUILD_CLI)
  spatia_test(test_cli cli/test_cli.cpp)
  target_compile_definitions(test_cli PRIVATE SPATIA_EXE="$<TARGET_FILE:spatia>"
                                              SPATIA_TEST_TMP="${CMAKE_BINARY_DIR}/test_tmp")
  target_link_libraries(test_cli PRIVATE nlohmann_json::nlohmann_json)
  target_include_directories(test_cli PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  add_dependencies(test_cli spatia)
endif()

if(SPATIA_BUILD_VIEWER)
  find_program(SPATIA_XVFB_RUN xvfb-run REQUIRED)
  spatia_test(test_viewer viewer/test_viewer.cpp)
  target_compile_definitions(test_viewer PRIVATE SPATIA_EXE="$<TARGET_FILE:spatia>"
                                                 SPATIA_TEST_TMP="${CMAKE_BINARY_DIR}/test_tmp"
                                                 SPATIA_XVFB_RUN="${SPATIA_XVFB_RUN}")
  target_link_libraries(test_viewer PRIVATE nlohmann_json::nlohmann_json PkgConfig::STB)
  target_include_directories(test_viewer PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  add_dependencies(test_viewer spatia)
endif()

if(SPATIA_BUILD_ISO)
  spatia_test(test_iso iso/test_iso.cpp)
  target_link_libraries(test_iso PRIVATE spatia_iso ZLIB::ZLIB)
  target_include_directories(test_iso PRIVATE ${SPATIA_NIFTI_INCLUDE})
  target_compile_definitions(test_iso PRIVATE SPATIA_TEST_TMP="${CMAKE_BINARY_DIR}/test_tmp")
endif()

# The fuzz target's entry point, replayed on its corpus with the normal compiler.
add_executable(fuzz_csv_replay ${PROJECT_SOURCE_DIR}/fuzz/csv_fuzz.cpp ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
target_link_libraries(fuzz_csv_replay PRIVATE spatia_particles spatia_warnings)
add_test(NAME fuzz_csv_corpus COMMAND fuzz_csv_replay ${PROJECT_SOURCE_DIR}/fuzz/corpus/csv)
