#include "spatia/core/file_io.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace spatia {

Status write_file_atomic(const std::string& path, std::string_view data) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Error{ErrorCode::io, tmp + ": cannot open for writing"};
    out.write(data.data(), static_cast<std::streamsize>(data.size()));
    out.close();
    if (!out) {
      std::remove(tmp.c_str());
      return Error{ErrorCode::io, tmp + ": write failed (disk full?)"};
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    return Error{ErrorCode::io, path + ": cannot rename into place: " + ec.message()};
  }
  return {};
}

}  // namespace spatia
