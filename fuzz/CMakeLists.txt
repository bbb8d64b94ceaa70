# libFuzzer targets; configure with CC=clang CXX=clang++ -DSPATIA_BUILD_FUZZ=ON.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SPATIA_BUILD_FUZZ needs clang (libFuzzer)")
endif()
add_executable(fuzz_csv csv_fuzz.cpp)
target_compile_options(fuzz_csv PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_csv PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_csv PRIVATE spatia_particles)
