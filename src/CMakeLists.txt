# ---- core ----------------------------------------------------------------------------------
add_library(spatia_core
  core/thread_pool.cpp
  core/progress.cpp
  core/file_io.cpp)
target_include_directories(spatia_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(spatia_core PUBLIC Threads::Threads PRIVATE spatia_warnings)
target_compile_features(spatia_core PUBLIC cxx_std_20)

# ---- particles -----------------------------------------------------------------------------
add_library(spatia_particles
  particles/backend.cpp
  particles/world.cpp
  particles/naive.cpp
  particles/grid.cpp
  particles/pairs.cpp
  particles/csv.cpp
  particles/stats.cpp
  # The CUDA backends (issue 3) will replace this stub when SPATIA_HAVE_CUDA is on.
  particles/gpu_stub.cpp)
target_link_libraries(spatia_particles PUBLIC spatia_core PRIVATE fmt::fmt spatia_warnings)
# sqrtf must not set errno, so that the overlap loops vectorise; no other fast-math. No
# FMA contraction either: the same build gives the same bits on every x86-64 level.
target_compile_options(spatia_particles PRIVATE -fno-math-errno -ffp-contract=off)

# ---- scenes (shared by tests, benchmarks and the viewer) -------------------------------------
add_library(spatia_scenes ${PROJECT_SOURCE_DIR}/scenes/particles.cpp)
target_include_directories(spatia_scenes PUBLIC ${PROJECT_SOURCE_DIR}/scenes)
target_link_libraries(spatia_scenes PUBLIC spatia_particles PRIVATE fmt::fmt spatia_warnings)
