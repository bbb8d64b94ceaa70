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

bool blank(char ch) { return ch == ' ' || ch == '\t' || ch == '\r'; }

// Splits a line at `delim` into at most `max` fields (trimmed); returns the field count,
// which may exceed max ("too many"). A field may be wrapped in double quotes, as R and
// spreadsheets write them: the delimiter inside is text, "" is one quote (kept as written:
// no field that needs it is a number or one of x, y, r), blanks around the quotes are
// dropped. `bad` is set to what is wrong with a quoted field, if anything.
std::size_t split(std::string_view line, char delim, std::string_view* fields, std::size_t max,
                  const char*& bad) {
  std::size_t count = 0;
  std::size_t i = 0;
  bad = nullptr;
  for (;;) {
    std::size_t b = i;
    while (b < line.size() && line[b] != delim && blank(line[b])) ++b;
    std::string_view f;
    std::size_t end;  // where the field's delimiter is, or npos
    if (b < line.size() && line[b] == '"') {
      std::size_t q = b + 1;
      for (;;) {
        q = line.find('"', q);
        if (q == std::string_view::npos) {
          bad = "a quoted field has no closing quote";
          return count + 1;
        }
        if (q + 1 < line.size() && line[q + 1] == '"') {
          q += 2;
          continue;
        }
        break;
      }
      f = line.substr(b + 1, q - b - 1);
      std::size_t a = q + 1;
      while (a < line.size() && line[a] != delim && blank(line[a])) ++a;
      if (a < line.size() && line[a] != delim) {
        bad = "text after a quoted field's closing quote";
        return count + 1;
      }
      end = a < line.size() ? a : std::string_view::npos;
    } else {
      end = line.find(delim, i);
      f = trim(end == std::string_view::npos ? line.substr(i) : line.substr(i, end - i));
    }
    if (count < max) fields[count] = f;
    ++count;
    if (end == std::string_view::npos) return count;
    i = end + 1;
  }
}

// The header's delimiter: a comma where there is one, else a tab or a semicolon (the
// spreadsheets' other CSV dialects), else a comma (a one-column header).
char detect_delimiter(std::string_view header) {
  for (const char d : {',', '\t', ';'})
    if (header.find(d) != std::string_view::npos) return d;
  return ',';
}

// x, y or r, in either case: 0, 1 or 2; else -1.
int coordinate_name(std::string_view f) {
  if (f.size() != 1) return -1;
  switch (f[0]) {
    case 'x': case 'X': return 0;
    case 'y': case 'Y': return 1;
    case 'r': case 'R': return 2;
    default: return -1;
  }
}

}  // namespace

Result<Circles> parse_circles_csv(std::string_view text, const std::string& source) {
  constexpr std::size_t kMaxColumns = 64;
  std::array<std::string_view, kMaxColumns> fields{};
  std::size_t columns = 0;
  int col[3] = {-1, -1, -1};  // x, y, r
  char delim = ',';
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
    if (!have_header) {
      if (line_no == 1 && line.size() >= 3 && static_cast<unsigned char>(line[0]) == 0xEF &&
          static_cast<unsigned char>(line[1]) == 0xBB && static_cast<unsigned char>(line[2]) == 0xBF) {
        line.remove_prefix(3);  // UTF-8 byte order mark
      }
      delim = detect_delimiter(line);
    }
    const char* bad = nullptr;
    const std::size_t n = split(line, delim, fields.data(), kMaxColumns, bad);
    if (bad != nullptr) return fail(fmt::format("field {}: {}", n, bad));
    if (!have_header) {
      if (n > kMaxColumns) return fail(fmt::format("header has more than {} columns", kMaxColumns));
      for (std::size_t c = 0; c < n; ++c) {
        const int which = coordinate_name(fields[c]);
        if (which < 0) continue;
        if (col[which] >= 0) return fail(fmt::format("header names column '{}' twice", fields[c]));
        col[which] = static_cast<int>(c);
      }
      std::string missing;
      if (col[0] < 0) missing += " x";
      if (col[1] < 0) missing += " y";
      if (col[2] < 0) missing += " r";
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
    const char* names[3] = {"x", "y", "r"};
    for (int k = 0; k < 3; ++k) {
      const std::string_view f = fields[static_cast<std::size_t>(col[k])];
      if (f.empty()) return fail(fmt::format("column '{}' is empty", names[k]));
      const char* b = f.data();
      const char* e = f.data() + f.size();
      if (*b == '+') ++b;  // from_chars does not take a leading '+'
      const auto [end, ec] = std::from_chars(b, e, v[k]);
      if (ec == std::errc::result_out_of_range) {
        return fail(fmt::format("column '{}': '{}' is out of double range", names[k], excerpt(f)));
      }
      if (ec != std::errc() || end != e) {
        const bool decimal_comma = delim != ',' && f.find(',') != std::string_view::npos;
        return fail(fmt::format("column '{}': '{}' is not a number{}", names[k], excerpt(f),
                                decimal_comma ? " (a decimal comma? write 0.5, not 0,5)" : ""));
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
