// spatia/iso/mesh_io.hpp — mesh files: binary STL (default), ASCII STL, PLY (binary little
// endian, with normals) and OBJ (with normals). Writers go through a temporary file renamed
// into place, so a failure never leaves half a mesh or replaces a good one. The readers
// (for tests and round trips; STL has a fuzz target) check every count against the file.
#pragma once

#include <string>
#include <string_view>

#include "spatia/core/error.hpp"
#include "spatia/core/mesh.hpp"

namespace spatia::iso {

enum class MeshFormat { stl, stl_ascii, ply, obj };

Result<MeshFormat> parse_mesh_format(std::string_view name);
std::string_view mesh_format_name(MeshFormat f);
/// The format a file name implies (.stl, .ply, .obj), binary STL otherwise.
MeshFormat format_for_path(const std::string& path);

Status write_mesh(const Mesh& m, const std::string& path, MeshFormat format);

/// Reads STL (binary or ASCII, told apart by content), PLY (ASCII or binary little endian,
/// float x y z [nx ny nz], faces as lists) or OBJ (v, vn, f). STL has no shared vertices:
/// its corners are welded by exact position.
Result<Mesh> read_mesh(const std::string& path);
/// The same from bytes in memory, `name` for messages (the fuzz target's entry).
Result<Mesh> read_mesh_bytes(std::string_view bytes, MeshFormat format, const std::string& name);

}  // namespace spatia::iso
