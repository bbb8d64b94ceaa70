#include "spatia/core/file_io.hpp"

#include <cstdio>
#include <filesystem>

namespace spatia {

Status write_file_atomic(const std::string& path, std::string_view data) {
  AtomicFile f;
  if (Status s = f.open(path); !s) return s;
  f.write(data);
  return f.commit();
}

AtomicFile::~AtomicFile() {
  if (f_) {
    std::fclose(f_);
    std::remove(tmp_.c_str());
  }
}

Status AtomicFile::open(const std::string& path) {
  path_ = path;
  tmp_ = path + ".tmp";
  f_ = std::fopen(tmp_.c_str(), "wb");
  if (!f_) return Error{ErrorCode::io, tmp_ + ": cannot open for writing"};
  std::setvbuf(f_, nullptr, _IOFBF, 1 << 20);
  failed_ = false;
  return {};
}

void AtomicFile::write(const void* data, std::size_t bytes) {
  if (!f_ || failed_) return;
  if (std::fwrite(data, 1, bytes, f_) != bytes) failed_ = true;
}

Status AtomicFile::commit() {
  if (!f_) return Error{ErrorCode::io, path_ + ": not open"};
  const bool closed = std::fclose(f_) == 0;
  f_ = nullptr;
  if (failed_ || !closed) {
    std::remove(tmp_.c_str());
    return Error{ErrorCode::io, tmp_ + ": write failed (disk full?)"};
  }
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) {
    std::remove(tmp_.c_str());
    return Error{ErrorCode::io, path_ + ": cannot rename into place: " + ec.message()};
  }
  return {};
}

}  // namespace spatia
