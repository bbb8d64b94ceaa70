// libFuzzer target for the mesh readers (STL binary/ASCII, PLY, OBJ; the first byte picks
// the format): a mesh whose every index is in range, or an error; never a crash or an
// allocation sized by an unchecked count.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "spatia/iso/mesh_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  using spatia::iso::MeshFormat;
  const MeshFormat f = data[0] % 3 == 0 ? MeshFormat::stl : data[0] % 3 == 1 ? MeshFormat::ply : MeshFormat::obj;
  const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  auto m = spatia::iso::read_mesh_bytes(bytes, f, "fuzz");
  if (m.ok()) {
    for (const auto& t : m->triangles)
      for (auto i : t)
        if (i >= m->positions.size()) std::abort();
    for (const auto& p : m->positions)
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) std::abort();
  }
  return 0;
}
