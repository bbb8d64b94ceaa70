// csv.cpp — circles from CSV. A hand-written scanner: one pass, no allocation per field,
// every failure reported with source:line and the column's name.
#include "spatia/particles/csv.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace spatia::particles {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

// Printable excerpt of a field for messages (bounded, control bytes escaped).
std::string excerpt(std::string_view s) {
  std::string out;
  for (char ch : s.substr(0, 40)) {
    const auto u = static_cast<unsigned char>(ch);
    if (u < 0x20 || u >= 0x7f) {
      out += fmt::format("\\x{:02x}", u);
    } else {
      out += ch;
    }
  }
  if (s.size() > 40) out += "...";
  return out;
}

// Splits a line at commas into at most `max` fields; returns the field count (which may
// exceed max, meaning "too many").
std::size_t split(std::string_view line, std::string_view* fields, std::size_t max) {
  std::size_t count = 0;
  for (;;) {
    const std::size_t comma = line.find(',');
    const std::string_view f = comma == std::string_view::npos ? line : line.substr(0, comma);
    if (count < max) fields[count] = trim(f);
    ++count;
    if (comma == std::string_view::npos) return count;
    line.remove_prefix(comma + 1);
  }
}

}  // namespace

Result<Circles> parse_circles_csv(std::string_view text, const std::string& source) {
  constexpr std::size_t kMaxColumns = 64;
  std::array<std::string_view, kMaxColumns> fields{};
  std::size_t columns = 0;
  int col_x = -1, col_y = -1, col_r = -1;
  bool have_header = false;
  Circles out;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  auto fail = [&](std::string what) {
    return Error{ErrorCode::invalid_input, fmt::format("{}:{}: {}", source, line_no, what)};
  };
  if (text.empty()) {
    return Error{ErrorCode::invalid_input,
                 fmt::format("{}: empty file (expected a header line 'x,y,r')", source)};
  }
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    std::string_view line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    if (line.find('\0') != std::string_view::npos) return fail("NUL byte in line (binary file?)");
    if (trim(line).empty()) continue;
    const std::size_t n = split(line, fields.data(), kMaxColumns);
    if (!have_header) {
      if (line_no == 1 && line.size() >= 3 && static_cast<unsigned char>(line[0]) == 0xEF &&
          static_cast<unsigned char>(line[1]) == 0xBB && static_cast<unsigned char>(line[2]) == 0xBF) {
        fields[0] = trim(fields[0].substr(3));  // UTF-8 byte order mark
      }
      if (n > kMaxColumns) return fail(fmt::format("header has more than {} columns", kMaxColumns));
      for (std::size_t c = 0; c < n; ++c) {
        int* slot = fields[c] == "x" ? &col_x : fields[c] == "y" ? &col_y : fields[c] == "r" ? &col_r : nullptr;
        if (slot == nullptr) continue;
        if (*slot >= 0) return fail(fmt::format("header names column '{}' twice", fields[c]));
        *slot = static_cast<int>(c);
      }
      std::string missing;
      if (col_x < 0) missing += " x";
      if (col_y < 0) missing += " y";
      if (col_r < 0) missing += " r";
      if (!missing.empty()) {
        return fail(fmt::format("header '{}' lacks column(s){} (expected a header like 'x,y,r')",
                                excerpt(trim(line)), missing));
      }
      columns = n;
      have_header = true;
      continue;
    }
    if (n != columns) {
      return fail(fmt::format("{} fields, but the header has {} columns", n, columns));
    }
    double v[3];
    const int cols[3] = {col_x, col_y, col_r};
    const char* names[3] = {"x", "y", "r"};
    for (int k = 0; k < 3; ++k) {
      const std::string_view f = fields[static_cast<std::size_t>(cols[k])];
      if (f.empty()) return fail(fmt::format("column '{}' is empty", names[k]));
      const char* b = f.data();
      const char* e = f.data() + f.size();
      if (*b == '+') ++b;  // from_chars does not take a leading '+'
      const auto [end, ec] = std::from_chars(b, e, v[k]);
      if (ec == std::errc::result_out_of_range) {
        return fail(fmt::format("column '{}': '{}' is out of double range", names[k], excerpt(f)));
      }
      if (ec != std::errc() || end != e) {
        return fail(fmt::format("column '{}': '{}' is not a number", names[k], excerpt(f)));
      }
      if (!std::isfinite(v[k])) {
        return fail(fmt::format("column '{}': '{}' is not finite", names[k], excerpt(f)));
      }
    }
    if (!(v[2] > 0.0)) return fail(fmt::format("column 'r': radius {} must be > 0", v[2]));
    if (out.x.size() >= std::size_t{1} << 31) return fail("more than 2^31 rows");
    out.x.push_back(v[0]);
    out.y.push_back(v[1]);
    out.r.push_back(v[2]);
  }
  if (!have_header) {
    return Error{ErrorCode::invalid_input,
                 fmt::format("{}: no header line (expected 'x,y,r')", source)};
  }
  return out;
}

Result<Circles> read_circles_csv(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return invalid_input(fmt::format("{}: is a directory, not a CSV file", path));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return invalid_input(fmt::format("{}: cannot open for reading", path));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return Error{ErrorCode::io, fmt::format("{}: read error", path)};
  return parse_circles_csv(ss.view(), path);
}

}  // namespace spatia::particles
