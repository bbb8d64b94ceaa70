// spatia/core/file_io.hpp — writing output files so that a failure never leaves half a
// file or clobbers a good one.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

#include "spatia/core/error.hpp"

namespace spatia {

/// Writes `data` to `path` + ".tmp", then renames it over `path`. On any failure the
/// temporary file is removed, `path` is untouched, and the error names the file (io).
Status write_file_atomic(const std::string& path, std::string_view data);

/// The streaming form: write() to a temporary file beside `path`, then commit() renames it
/// into place. Destroyed without a successful commit(), it removes the temporary file and
/// leaves `path` untouched.
class AtomicFile {
 public:
  AtomicFile() = default;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();
  Status open(const std::string& path);
  /// Buffered; errors are reported by commit().
  void write(const void* data, std::size_t bytes);
  void write(std::string_view s) { write(s.data(), s.size()); }
  Status commit();

 private:
  std::string path_, tmp_;
  std::FILE* f_ = nullptr;
  bool failed_ = false;
};

}  // namespace spatia
