#include "spatia/iso/mesh_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>

#include "spatia/core/file_io.hpp"

namespace spatia::iso {

Result<MeshFormat> parse_mesh_format(std::string_view name) {
  if (name == "stl") return MeshFormat::stl;
  if (name == "stl-ascii") return MeshFormat::stl_ascii;
  if (name == "ply") return MeshFormat::ply;
  if (name == "obj") return MeshFormat::obj;
  return invalid_input(fmt::format("unknown mesh format '{}' (expected stl, stl-ascii, ply or obj)", name));
}

std::string_view mesh_format_name(MeshFormat f) {
  switch (f) {
    case MeshFormat::stl: return "stl";
    case MeshFormat::stl_ascii: return "stl-ascii";
    case MeshFormat::ply: return "ply";
    case MeshFormat::obj: return "obj";
  }
  return "?";
}

MeshFormat format_for_path(const std::string& path) {
  auto ends = [&](const char* ext) {
    const std::size_t n = std::strlen(ext);
    if (path.size() < n) return false;
    for (std::size_t i = 0; i < n; ++i)
      if (std::tolower(static_cast<unsigned char>(path[path.size() - n + i])) != ext[i]) return false;
    return true;
  };
  if (ends(".ply")) return MeshFormat::ply;
  if (ends(".obj")) return MeshFormat::obj;
  return MeshFormat::stl;
}

namespace {

std::array<float, 3> face_normal(const Mesh& m, const std::array<std::uint32_t, 3>& t) {
  const auto& a = m.positions[t[0]];
  const auto& b = m.positions[t[1]];
  const auto& c = m.positions[t[2]];
  const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (len > 0)
    for (double& x : n) x /= len;
  return {static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2])};
}

void put_le(std::string& s, const void* p, std::size_t n) { s.append(static_cast<const char*>(p), n); }

}  // namespace

Status write_mesh(const Mesh& m, const std::string& path, MeshFormat format) {
  for (const auto& t : m.triangles)
    for (auto i : t)
      if (i >= m.positions.size()) return invalid_input("mesh: a triangle refers to a missing vertex");
  AtomicFile f;
  if (Status s = f.open(path); !s) return s;
  std::string buf;
  auto flush = [&](bool force) {
    if (force || buf.size() > (1u << 20)) {
      f.write(buf);
      buf.clear();
    }
  };
  const bool has_normals = m.normals.size() == m.positions.size();
  switch (format) {
    case MeshFormat::stl: {
      char header[80] = {};
      std::snprintf(header, sizeof header, "spatia binary STL, %zu triangles", m.triangles.size());
      put_le(buf, header, 80);
      const auto count = static_cast<std::uint32_t>(m.triangles.size());
      put_le(buf, &count, 4);
      for (const auto& t : m.triangles) {
        const auto n = face_normal(m, t);
        put_le(buf, n.data(), 12);
        for (auto i : t) put_le(buf, m.positions[i].data(), 12);
        const std::uint16_t attr = 0;
        put_le(buf, &attr, 2);
        flush(false);
      }
      break;
    }
    case MeshFormat::stl_ascii: {
      buf += "solid spatia\n";
      for (const auto& t : m.triangles) {
        const auto n = face_normal(m, t);
        buf += fmt::format(" facet normal {:e} {:e} {:e}\n  outer loop\n", n[0], n[1], n[2]);
        for (auto i : t) {
          const auto& p = m.positions[i];
          buf += fmt::format("   vertex {:e} {:e} {:e}\n", p[0], p[1], p[2]);
        }
        buf += "  endloop\n endfacet\n";
        flush(false);
      }
      buf += "endsolid spatia\n";
      break;
    }
    case MeshFormat::ply: {
      buf += fmt::format("ply\nformat binary_little_endian 1.0\ncomment spatia\nelement vertex {}\n"
                         "property float x\nproperty float y\nproperty float z\n{}"
                         "element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
                         m.positions.size(),
                         has_normals ? "property float nx\nproperty float ny\nproperty float nz\n" : "",
                         m.triangles.size());
      for (std::size_t i = 0; i < m.positions.size(); ++i) {
        put_le(buf, m.positions[i].data(), 12);
        if (has_normals) put_le(buf, m.normals[i].data(), 12);
        flush(false);
      }
      for (const auto& t : m.triangles) {
        const unsigned char three = 3;
        put_le(buf, &three, 1);
        put_le(buf, t.data(), 12);
        flush(false);
      }
      break;
    }
    case MeshFormat::obj: {
      buf += fmt::format("# spatia: {} vertices, {} triangles\n", m.positions.size(), m.triangles.size());
      for (const auto& p : m.positions) {
        buf += fmt::format("v {} {} {}\n", p[0], p[1], p[2]);
        flush(false);
      }
      if (has_normals) {
        for (const auto& n : m.normals) {
          buf += fmt::format("vn {} {} {}\n", n[0], n[1], n[2]);
          flush(false);
        }
      }
      for (const auto& t : m.triangles) {
        if (has_normals) {
          buf += fmt::format("f {0}//{0} {1}//{1} {2}//{2}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        } else {
          buf += fmt::format("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        flush(false);
      }
      break;
    }
  }
  flush(true);
  return f.commit();
}

// ---- readers -----------------------------------------------------------------------------
namespace {

struct Welder {
  Mesh& m;
  std::map<std::array<float, 3>, std::uint32_t> index;
  std::uint32_t add(const std::array<float, 3>& p) {
    auto [it, inserted] = index.try_emplace(p, static_cast<std::uint32_t>(m.positions.size()));
    if (inserted) m.positions.push_back(p);
    return it->second;
  }
};

bool finite3(const std::array<float, 3>& p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

// Whitespace-separated tokens with line numbers, for the text formats.
struct Tokens {
  std::string_view s;
  std::size_t pos = 0;
  int line = 1;
  bool next(std::string_view& tok) {
    while (pos < s.size() && std::isspace(static_cast<unsigned char>(s[pos]))) {
      if (s[pos] == '\n') ++line;
      ++pos;
    }
    if (pos >= s.size()) return false;
    const std::size_t b = pos;
    while (pos < s.size() && !std::isspace(static_cast<unsigned char>(s[pos]))) ++pos;
    tok = s.substr(b, pos - b);
    return true;
  }
};

bool to_float(std::string_view t, float& v) {
  // from_chars for float is in libstdc++ 11+.
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

Result<Mesh> read_stl(std::string_view b, const std::string& name) {
  Mesh m;
  Welder w{m, {}};
  // Binary when the size matches its triangle count (ASCII files may start with "solid" too).
  if (b.size() >= 84) {
    std::uint32_t n;
    std::memcpy(&n, b.data() + 80, 4);
    if (static_cast<std::uint64_t>(n) * 50 + 84 == b.size()) {
      m.triangles.reserve(n);
      for (std::uint32_t t = 0; t < n; ++t) {
        const char* f = b.data() + 84 + static_cast<std::size_t>(t) * 50;
        std::array<std::uint32_t, 3> tri{};
        for (int k = 0; k < 3; ++k) {
          std::array<float, 3> p;
          std::memcpy(p.data(), f + 12 + 12 * k, 12);
          if (!finite3(p)) return invalid_input(fmt::format("{}: triangle {}: non-finite vertex", name, t));
          tri[static_cast<std::size_t>(k)] = w.add(p);
        }
        m.triangles.push_back(tri);
      }
      return m;
    }
  }
  Tokens tk{b};
  std::string_view tok;
  if (!tk.next(tok) || tok != "solid") {
    return invalid_input(fmt::format("{}: not an STL file (binary size does not match its count, and no 'solid')", name));
  }
  std::array<std::uint32_t, 3> tri{};
  int corner = 0;
  while (tk.next(tok)) {
    if (tok == "vertex") {
      std::array<float, 3> p;
      for (float& x : p) {
        std::string_view num;
        if (!tk.next(num) || !to_float(num, x)) return invalid_input(fmt::format("{}:{}: bad vertex coordinate", name, tk.line));
      }
      if (!finite3(p)) return invalid_input(fmt::format("{}:{}: non-finite vertex", name, tk.line));
      if (corner >= 3) return invalid_input(fmt::format("{}:{}: more than 3 vertices in a facet", name, tk.line));
      tri[static_cast<std::size_t>(corner++)] = w.add(p);
    } else if (tok == "endfacet") {
      if (corner != 3) return invalid_input(fmt::format("{}:{}: facet with {} vertices", name, tk.line, corner));
      m.triangles.push_back(tri);
      corner = 0;
    } else if (tok == "endsolid") {
      return m;
    }
  }
  return invalid_input(fmt::format("{}: ASCII STL ends without 'endsolid'", name));
}

Result<Mesh> read_obj(std::string_view b, const std::string& name) {
  Mesh m;
  PodVector<std::array<float, 3>> vn;
  std::vector<std::uint32_t> normal_of;  // per position, from the faces' v//vn
  std::istringstream in{std::string(b)};
  std::string line;
  int ln = 0;
  while (std::getline(in, line)) {
    ++ln;
    std::istringstream ls(line);
    std::string kind;
    if (!(ls >> kind) || kind[0] == '#') continue;
    if (kind == "v" || kind == "vn") {
      std::array<float, 3> p{};
      if (!(ls >> p[0] >> p[1] >> p[2]) || !finite3(p)) return invalid_input(fmt::format("{}:{}: bad {}", name, ln, kind));
      (kind == "v" ? m.positions : vn).push_back(p);
    } else if (kind == "f") {
      std::vector<std::uint32_t> poly;
      std::string corner;
      while (ls >> corner) {
        long long vi = 0, ni = 0;
        const auto s1 = corner.find('/');
        if (std::sscanf(corner.c_str(), "%lld", &vi) != 1) return invalid_input(fmt::format("{}:{}: bad face corner '{}'", name, ln, corner));
        const auto s2 = s1 == std::string::npos ? std::string::npos : corner.find('/', s1 + 1);
        if (s2 != std::string::npos) std::sscanf(corner.c_str() + s2 + 1, "%lld", &ni);
        const long long nv = static_cast<long long>(m.positions.size());
        if (vi < 0) vi = nv + 1 + vi;  // relative
        if (vi < 1 || vi > nv) return invalid_input(fmt::format("{}:{}: vertex {} does not exist", name, ln, vi));
        const auto idx = static_cast<std::uint32_t>(vi - 1);
        if (ni != 0) {
          if (ni < 0) ni = static_cast<long long>(vn.size()) + 1 + ni;
          if (ni < 1 || ni > static_cast<long long>(vn.size())) return invalid_input(fmt::format("{}:{}: normal {} does not exist", name, ln, ni));
          if (normal_of.size() < m.positions.size()) normal_of.resize(m.positions.size(), 0);
          normal_of[idx] = static_cast<std::uint32_t>(ni);
        }
        poly.push_back(idx);
      }
      if (poly.size() < 3) return invalid_input(fmt::format("{}:{}: face with {} corners", name, ln, poly.size()));
      for (std::size_t k = 1; k + 1 < poly.size(); ++k) m.triangles.push_back({poly[0], poly[k], poly[k + 1]});
    }
  }
  if (!normal_of.empty()) {
    m.normals.assign(m.positions.size(), {0, 0, 0});
    for (std::size_t i = 0; i < normal_of.size(); ++i)
      if (normal_of[i]) m.normals[i] = vn[normal_of[i] - 1];
  }
  return m;
}

Result<Mesh> read_ply(std::string_view b, const std::string& name) {
  const std::size_t end = b.find("end_header");
  if (b.substr(0, 3) != "ply" || end == std::string_view::npos) return invalid_input(name + ": not a PLY file");
  std::istringstream hs{std::string(b.substr(0, end))};
  std::string line, format;
  std::uint64_t nv = 0, nf = 0;
  std::vector<std::string> vprops;
  std::string element;
  while (std::getline(hs, line)) {
    std::istringstream ls(line);
    std::string k;
    ls >> k;
    if (k == "format") {
      ls >> format;
    } else if (k == "element") {
      std::uint64_t n = 0;
      ls >> element >> n;
      (element == "vertex" ? nv : nf) = element == "vertex" || element == "face" ? n : 0;
    } else if (k == "property" && element == "vertex") {
      std::string type, pname;
      ls >> type >> pname;
      if (type != "float" && type != "float32") return Error{ErrorCode::unsupported, name + ": only float vertex properties are read"};
      vprops.push_back(pname);
    }
  }
  std::size_t body = end + std::strlen("end_header");
  if (body < b.size() && b[body] == '\r') ++body;
  if (body < b.size() && b[body] == '\n') ++body;
  const std::size_t stride = vprops.size() * 4;
  auto prop = [&](const char* p) {
    for (std::size_t i = 0; i < vprops.size(); ++i)
      if (vprops[i] == p) return static_cast<int>(i);
    return -1;
  };
  const int ix = prop("x"), iy = prop("y"), iz = prop("z"), inx = prop("nx");
  if (ix < 0 || iy < 0 || iz < 0) return invalid_input(name + ": PLY vertices need x, y and z");
  // Counts against the bytes that follow, before allocating.
  if (nv > b.size() || nf > b.size()) return invalid_input(name + ": PLY counts exceed the file");
  Mesh m;
  if (format == "binary_little_endian") {
    if (nv * stride > b.size() - body) return invalid_input(name + ": PLY vertex data truncated");
    m.positions.resize(nv);
    if (inx >= 0) m.normals.resize(nv);
    for (std::size_t i = 0; i < nv; ++i) {
      const char* p = b.data() + body + i * stride;
      auto get = [&](int k) {
        float v;
        std::memcpy(&v, p + 4 * k, 4);
        return v;
      };
      m.positions[i] = {get(ix), get(iy), get(iz)};
      if (!finite3(m.positions[i])) return invalid_input(fmt::format("{}: vertex {}: non-finite", name, i));
      if (inx >= 0) m.normals[i] = {get(inx), get(inx + 1), get(inx + 2)};
    }
    std::size_t at = body + nv * stride;
    for (std::size_t f = 0; f < nf; ++f) {
      if (at + 1 > b.size()) return invalid_input(fmt::format("{}: PLY face {} truncated", name, f));
      const auto cnt = static_cast<unsigned char>(b[at++]);
      if (cnt < 3 || at + 4u * cnt > b.size()) return invalid_input(fmt::format("{}: PLY face {} bad", name, f));
      std::vector<std::uint32_t> poly(cnt);
      std::memcpy(poly.data(), b.data() + at, 4u * cnt);
      at += 4u * cnt;
      for (auto v : poly)
        if (v >= nv) return invalid_input(fmt::format("{}: PLY face {} refers to vertex {}", name, f, v));
      for (std::size_t k = 1; k + 1 < poly.size(); ++k) m.triangles.push_back({poly[0], poly[k], poly[k + 1]});
    }
    return m;
  }
  if (format != "ascii") return Error{ErrorCode::unsupported, name + ": PLY format '" + format + "' is not read"};
  Tokens tk{b.substr(body)};
  std::string_view tok;
  for (std::size_t i = 0; i < nv; ++i) {
    std::vector<float> vals(vprops.size());
    for (float& x : vals)
      if (!tk.next(tok) || !to_float(tok, x)) return invalid_input(fmt::format("{}: PLY vertex {} bad", name, i));
    m.positions.push_back({vals[static_cast<std::size_t>(ix)], vals[static_cast<std::size_t>(iy)], vals[static_cast<std::size_t>(iz)]});
  }
  for (std::size_t f = 0; f < nf; ++f) {
    unsigned cnt = 0;
    if (!tk.next(tok) || std::from_chars(tok.data(), tok.data() + tok.size(), cnt).ec != std::errc() || cnt < 3 || cnt > 255)
      return invalid_input(fmt::format("{}: PLY face {} bad", name, f));
    std::vector<std::uint32_t> poly(cnt);
    for (auto& v : poly)
      if (!tk.next(tok) || std::from_chars(tok.data(), tok.data() + tok.size(), v).ec != std::errc() || v >= nv)
        return invalid_input(fmt::format("{}: PLY face {} bad index", name, f));
    for (std::size_t k = 1; k + 1 < poly.size(); ++k) m.triangles.push_back({poly[0], poly[k], poly[k + 1]});
  }
  return m;
}

}  // namespace

Result<Mesh> read_mesh_bytes(std::string_view bytes, MeshFormat format, const std::string& name) {
  switch (format) {
    case MeshFormat::ply: return read_ply(bytes, name);
    case MeshFormat::obj: return read_obj(bytes, name);
    default: return read_stl(bytes, name);
  }
}

Result<Mesh> read_mesh(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{ErrorCode::io, path + ": cannot open"};
  std::stringstream ss;
  ss << in.rdbuf();
  return read_mesh_bytes(ss.str(), format_for_path(path), path);
}

}  // namespace spatia::iso
