# The viewer shell and its scenes, compiled as objects straight into the spatia executable
# so that every scene's static registration is linked. Debian ships Dear ImGui's backends
# as sources (libimgui-dev's examples); they are compiled here.
# (glfw, PkgConfig::EPOXY, ::IMGUI and ::STB are found at the top level.)
set(SPATIA_IMGUI_BACKENDS /usr/share/doc/libimgui-dev/examples/backends CACHE PATH
    "Where libimgui-dev keeps the GLFW and OpenGL3 backend sources")

add_library(spatia_imgui_backends OBJECT
  ${SPATIA_IMGUI_BACKENDS}/imgui_impl_glfw.cpp
  ${SPATIA_IMGUI_BACKENDS}/imgui_impl_opengl3.cpp)
target_include_directories(spatia_imgui_backends PUBLIC /usr/include/imgui/backends)
target_link_libraries(spatia_imgui_backends PUBLIC PkgConfig::IMGUI glfw PkgConfig::EPOXY)
# GL entry points from libepoxy, as for the rest of the viewer, instead of the small loader
# ImGui 1.86 bundles (UBSan reports an out-of-bounds index in it).
target_compile_definitions(spatia_imgui_backends PRIVATE IMGUI_IMPL_OPENGL_LOADER_CUSTOM)
target_compile_options(spatia_imgui_backends PRIVATE -include epoxy/gl.h)

add_library(spatia_viewer OBJECT
  viewer.cpp
  gl_util.cpp
  particle_renderer.cpp
  scenes/particles_scene.cpp)
target_include_directories(spatia_viewer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(spatia_viewer PUBLIC spatia_particles spatia_scenes spatia_imgui_backends
  PkgConfig::EPOXY PkgConfig::STB glfw fmt::fmt CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE spatia_warnings)
target_compile_definitions(spatia_viewer PUBLIC SPATIA_HAVE_VIEWER)
if(SPATIA_BUILD_ISO)
  target_sources(spatia_viewer PRIVATE scenes/iso_scene.cpp)
  target_link_libraries(spatia_viewer PUBLIC spatia_iso)
endif()

# The drawing benchmark: the particle renderer in an EGL context, no window, no GLFW, so it
# runs on GPU machines without a display.
add_executable(bench_draw bench_draw.cpp particle_renderer.cpp gl_util.cpp)
target_include_directories(bench_draw PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bench_draw PRIVATE spatia_particles spatia_scenes PkgConfig::EPOXY
  PkgConfig::STB fmt::fmt CLI11::CLI11 spatia_warnings)
