// csv.cpp — circles from CSV. A hand-written scanner: one pass, no allocation per field,
// every failure reported with source:line and the column's name.
#include "spatia/particles/csv.hpp"

#include <fmt/format.h>

#include <algorithm>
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

// x, y, r, vx or vy, in either case: 0..4; else -1.
int column_name(std::string_view f) {
  static constexpr std::string_view kNames[] = {"x", "y", "r", "vx", "vy"};
  for (int c = 0; c < 5; ++c) {
    const std::string_view n = kNames[c];
    if (f.size() != n.size()) continue;
    bool same = true;
    for (std::size_t k = 0; k < n.size() && same; ++k)
      same = (f[k] | 0x20) == n[k];  // ASCII letters: either case
    if (same) return c;
  }
  return -1;
}

Result<ParticleRows> parse_rows(std::string_view text, const std::string& source, bool velocity);

}  // namespace

Result<Circles> parse_circles_csv(std::string_view text, const std::string& source) {
  auto rows = parse_rows(text, source, false);
  if (!rows) return rows.error();
  return std::move(rows->circles);
}

Result<ParticleRows> parse_particles_csv(std::string_view text, const std::string& source) {
  return parse_rows(text, source, true);
}

namespace {
// The one scanner: x, y, r and, with `velocity`, vx and vy where the header names them.
Result<ParticleRows> parse_rows(std::string_view text, const std::string& source, bool velocity) {
  constexpr std::size_t kMaxColumns = 64;
  std::array<std::string_view, kMaxColumns> fields{};
  std::size_t columns = 0;
  int col[5] = {-1, -1, -1, -1, -1};  // x, y, r, vx, vy
  int wanted = 3;                     // how many of them are read: 3, or 5 with velocities
  char delim = ',';
  bool have_header = false;
  ParticleRows out;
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
        const int which = column_name(fields[c]);
        if (which < 0 || (which >= 3 && !velocity)) continue;
        if (col[which] >= 0) return fail(fmt::format("header names column '{}' twice", fields[c]));
        col[which] = static_cast<int>(c);
      }
      if ((col[3] >= 0) != (col[4] >= 0)) {
        return fail(fmt::format("header '{}' names {} but not {} (velocities need both)",
                                excerpt(trim(line)), col[3] >= 0 ? "vx" : "vy",
                                col[3] >= 0 ? "vy" : "vx"));
      }
      if (col[3] >= 0) wanted = 5;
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
      {
        // At most one row a line, and a row is at least n + wanted bytes (its delimiters,
        // one character a number read, the newline): room for all of them at once, sized
        // by the text in memory (never more than the rows themselves would take), so the
        // columns are not regrown.
        const char* rest = text.data() + std::min(pos, text.size());
        const char* end = text.data() + text.size();
        const auto rest_bytes = static_cast<std::size_t>(end - rest);
        const auto lines = static_cast<std::size_t>(std::count(rest, end, '\n')) + 1;
        const std::size_t min_row = n + static_cast<std::size_t>(wanted);
        const std::size_t rows = std::min({lines, rest_bytes / min_row + 1, std::size_t{1} << 31});
        for (auto* v : {&out.circles.x, &out.circles.y, &out.circles.r}) v->reserve(rows);
        if (wanted == 5) {
          out.vx.reserve(rows);
          out.vy.reserve(rows);
        }
      }
      continue;
    }
    if (n != columns) {
      return fail(fmt::format("{} fields, but the header has {} columns", n, columns));
    }
    double v[5];
    const char* names[5] = {"x", "y", "r", "vx", "vy"};
    for (int k = 0; k < wanted; ++k) {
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
    Circles& c = out.circles;
    if (c.x.size() >= std::size_t{1} << 31) return fail("more than 2^31 rows");
    c.x.push_back(v[0]);
    c.y.push_back(v[1]);
    c.r.push_back(v[2]);
    if (wanted == 5) {
      out.vx.push_back(v[3]);
      out.vy.push_back(v[4]);
    }
  }
  if (!have_header) {
    return Error{ErrorCode::invalid_input,
                 fmt::format("{}: no header line (expected 'x,y,r')", source)};
  }
  return out;
}

Result<std::string> read_text(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return invalid_input(fmt::format("{}: is a directory, not a CSV file", path));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return invalid_input(fmt::format("{}: cannot open for reading", path));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return Error{ErrorCode::io, fmt::format("{}: read error", path)};
  return std::move(ss).str();
}
}  // namespace

Result<Circles> read_circles_csv(const std::string& path) {
  auto text = read_text(path);
  if (!text) return text.error();
  return parse_circles_csv(*text, path);
}

Result<ParticleRows> read_particles_csv(const std::string& path) {
  auto text = read_text(path);
  if (!text) return text.error();
  return parse_particles_csv(*text, path);
}

}  // namespace spatia::particles
