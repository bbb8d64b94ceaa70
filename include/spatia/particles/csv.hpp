// spatia/particles/csv.hpp — reading circles from CSV (header naming x, y and r).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "spatia/core/error.hpp"
#include "spatia/particles/pairs.hpp"

namespace spatia::particles {

/// Parses CSV text. The first non-empty line is a header that must name the columns x, y
/// and r (in any order, either case, each once; other columns are ignored); each later line
/// is one circle. Fields are separated by commas, or by tabs or semicolons where the header
/// has no comma; a field may be in double quotes (R's write.csv, spreadsheets). Accepts
/// CRLF line ends, a UTF-8 byte order mark, spaces around fields and a missing final
/// newline. A quoted field cannot span lines.
/// Errors name `source`, the 1-based line and the column: a missing header or column, a
/// row with too few or too many fields, text that is not a number, NaN or infinity, and
/// r <= 0. An empty input is an error; a header with no rows is zero circles.
Result<Circles> parse_circles_csv(std::string_view text, const std::string& source);

/// Reads a file and parses it; a file that cannot be opened is an invalid_input error
/// naming its path (a bad argument), a read failure midway an io error.
Result<Circles> read_circles_csv(const std::string& path);

/// Circles and, where the header also names vx and vy (both, or neither: one alone is an
/// error), their velocities: what `spatia particles run -o` writes, so a saved state can be
/// run on. vx and vy are empty when the file has no such columns.
struct ParticleRows {
  Circles circles;
  std::vector<double> vx, vy;
};
Result<ParticleRows> parse_particles_csv(std::string_view text, const std::string& source);
Result<ParticleRows> read_particles_csv(const std::string& path);

}  // namespace spatia::particles
