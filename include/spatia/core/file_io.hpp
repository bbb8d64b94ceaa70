// spatia/core/file_io.hpp — writing output files so that a failure never leaves half a
// file or clobbers a good one.
#pragma once

#include <string>
#include <string_view>

#include "spatia/core/error.hpp"

namespace spatia {

/// Writes `data` to `path` + ".tmp", then renames it over `path`. On any failure the
/// temporary file is removed, `path` is untouched, and the error names the file (io).
Status write_file_atomic(const std::string& path, std::string_view data);

}  // namespace spatia
