# ---- core ----------------------------------------------------------------------------------
add_library(spatia_core
  core/thread_pool.cpp
  core/progress.cpp
  core/file_io.cpp
  core/mesh.cpp)
target_include_directories(spatia_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(spatia_core PUBLIC Threads::Threads PRIVATE spatia_warnings)
target_compile_features(spatia_core PUBLIC cxx_std_20)

# ---- particles -----------------------------------------------------------------------------
add_library(spatia_particles
  particles/backend.cpp
  particles/world.cpp
  particles/naive.cpp
  particles/grid.cpp
  particles/grid_jacobi.cpp
  particles/grid_keys.cpp
  particles/cpu_steps.cpp
  particles/grid_gs_simd.cpp
  particles/pairs.cpp
  particles/csv.cpp
  particles/stats.cpp)
if(SPATIA_HAVE_CUDA)
  target_sources(spatia_particles PRIVATE particles/gpu/solvers.cu particles/gpu/pairs.cu)
  target_link_libraries(spatia_particles PUBLIC CUDA::cudart_static)
  # No FMA contraction (as on the CPU, below) and IEEE sqrt/division (nvcc's default), so
  # that naive-gpu reproduces the CPU naive backend bit for bit.
  target_compile_options(spatia_particles PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--fmad=false --Werror=all-warnings>)
else()
  target_sources(spatia_particles PRIVATE particles/gpu_stub.cpp)
endif()
target_link_libraries(spatia_particles PUBLIC spatia_core PRIVATE fmt::fmt spatia_warnings)
# sqrtf must not set errno, and the compiler may assume FP exceptions never trap (so that
# a select between a quotient and 1 is not kept as a branch around the division), so that
# the per-particle loops vectorise. Neither changes a value; no other fast-math (no
# reassociation). No FMA contraction either: the same build gives the same bits on every
# x86-64 level.
target_compile_options(spatia_particles PRIVATE
  $<$<COMPILE_LANGUAGE:CXX>:-fno-math-errno -fno-trapping-math -ffp-contract=off>)

# ---- scenes (shared by tests, benchmarks and the viewer) -------------------------------------
add_library(spatia_scenes ${PROJECT_SOURCE_DIR}/scenes/particles.cpp)
target_include_directories(spatia_scenes PUBLIC ${PROJECT_SOURCE_DIR}/scenes)
target_link_libraries(spatia_scenes PUBLIC spatia_particles PRIVATE fmt::fmt spatia_warnings)

# ---- iso -------------------------------------------------------------------------------------
# (nifticlib and zlib are found at the top level.)
if(SPATIA_BUILD_ISO)
  add_library(spatia_iso
    iso/nifti.cpp
    iso/marching_cubes.cpp
    iso/mesh_io.cpp)
  target_link_libraries(spatia_iso PUBLIC spatia_core PRIVATE ${SPATIA_NIFTI2_LIB} ${SPATIA_ZNZ_LIB}
    ZLIB::ZLIB fmt::fmt spatia_warnings)
  target_include_directories(spatia_iso PRIVATE ${SPATIA_NIFTI_INCLUDE})
endif()
