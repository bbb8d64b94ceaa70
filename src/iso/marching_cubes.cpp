// marching_cubes.cpp — isosurfaces by marching cubes, with a case table derived here from
// first principles rather than typed in, and a row-parallel, deterministic extraction.
//
// The case table
// --------------
// For each of the 256 inside/outside patterns of a cube's corners, the surface inside the
// cube is bounded by segments on the six faces. On a face, walk its four corners
// counter-clockwise as seen from outside the cube; every edge whose ends differ is a
// crossing, either "entering" (outside -> inside) or "leaving". Each entering crossing is
// joined to the next leaving one: with two crossings that is the only choice, and with four
// (diagonal corners inside) it separates the two inside corners. The rule looks at the
// face alone, so the two cubes sharing a face draw the same segments (in opposite
// directions): the surface has no cracks and every mesh edge on a face is shared by exactly
// two triangles. The segments chain into loops (each crossing edge ends one segment and
// starts another); each loop is oriented so that its normal points from the inside corners
// to the outside ones, then fanned into triangles.
//
// The extraction
// --------------
// Vertices live on crossing edges, one per edge, shared by the four cubes around it. They
// are numbered row by row (a row = fixed j, k): the row's x-edges, then its y-edges (from
// (i,j,k) to (i,j+1,k)), then its z-edges. Pass 1 counts each row's crossings and triangles
// in parallel; a prefix sum gives every row its place in the output; pass 2 writes
// vertices and triangles, again in parallel by rows. A cube finds the index of a vertex
// on a neighbouring row from that row's base plus the number of crossings before it, kept
// as running counters while the cube row is swept along i. The output is the same for any
// number of threads, and nothing larger than a few integers per row is kept besides the
// mesh.
#include "spatia/iso/marching_cubes.hpp"

#include <sys/mman.h>

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <bit>
#include <cstdint>
#include <functional>
#include <mutex>
#include <vector>

namespace spatia::iso {

namespace {

// Corner c of a cube is at (c & 1, (c >> 1) & 1, (c >> 2) & 1).
// Edges 0-3 run along x from corner (0, dy, dz), e = dy + 2 dz; edges 4-7 along y from
// (dx, 0, dz), e = 4 + dx + 2 dz; edges 8-11 along z from (dx, dy, 0), e = 8 + dx + 2 dy.
int edge_between(int a, int b) {
  if (a > b) std::swap(a, b);
  const int diff = a ^ b;
  if (diff == 1) return ((a >> 1) & 1) + 2 * ((a >> 2) & 1);
  if (diff == 2) return 4 + (a & 1) + 2 * ((a >> 2) & 1);
  return 8 + (a & 1) + 2 * ((a >> 1) & 1);  // diff == 4
}

void edge_corners(int e, int& a, int& b) {
  if (e < 4) {
    a = ((e & 1) << 1) | ((e >> 1) << 2);
    b = a | 1;
  } else if (e < 8) {
    const int m = e - 4;
    a = (m & 1) | ((m >> 1) << 2);
    b = a | 2;
  } else {
    const int m = e - 8;
    a = (m & 1) | ((m >> 1) << 1);
    b = a | 4;
  }
}

std::array<double, 3> corner_pos(int c) {
  return {static_cast<double>(c & 1), static_cast<double>((c >> 1) & 1), static_cast<double>((c >> 2) & 1)};
}

struct CaseTable {
  // Triangles of each case as edge triples, at most 12 edges -> at most 10 triangles.
  std::array<std::vector<std::array<std::uint8_t, 3>>, 256> tris;

  CaseTable() {
    for (int config = 0; config < 256; ++config) build(config);
  }

  void build(int config) {
    auto inside = [&](int c) { return (config >> c) & 1; };
    int next[12];
    std::fill(std::begin(next), std::end(next), -1);
    for (int axis = 0; axis < 3; ++axis) {
      const int u = axis == 0 ? 1 : 0;
      const int v = axis == 2 ? 1 : 2;
      for (int side = 0; side < 2; ++side) {
        // Face corners in (u, v) order (0,0) (1,0) (1,1) (0,1): normal e_u x e_v, which is
        // +x, -y, +z for axis 0, 1, 2. Reverse where that is not the outward normal.
        int q[4];
        const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        for (int k = 0; k < 4; ++k) q[k] = (side << axis) | (uv[k][0] << u) | (uv[k][1] << v);
        const int order_sign = axis == 1 ? -1 : 1;
        const int outward = side == 1 ? 1 : -1;
        if (order_sign != outward) std::swap(q[1], q[3]);
        // Crossings in counter-clockwise order: (edge, entering?)
        int cross_edge[4], n = 0;
        bool entering[4];
        for (int k = 0; k < 4; ++k) {
          const int a = q[k], b = q[(k + 1) % 4];
          if (inside(a) != inside(b)) {
            cross_edge[n] = edge_between(a, b);
            entering[n] = !inside(a);
            ++n;
          }
        }
        for (int k = 0; k < n; ++k) {
          if (!entering[k]) continue;
          for (int s = 1; s < n; ++s) {
            const int m = (k + s) % n;
            if (!entering[m]) {
              next[cross_edge[k]] = cross_edge[m];
              break;
            }
          }
        }
      }
    }
    bool used[12] = {};
    for (int start = 0; start < 12; ++start) {
      if (next[start] < 0 || used[start]) continue;
      std::vector<int> loop;
      for (int e = start; !used[e]; e = next[e]) {
        used[e] = true;
        loop.push_back(e);
      }
      orient(loop, inside);
      triangulate(loop, tris[static_cast<std::size_t>(config)]);
    }
  }

  // The two faces (axis * 2 + side) that edge e lies on.
  static std::array<int, 2> edge_faces(int e) {
    int a, b;
    edge_corners(e, a, b);
    const int along = e < 4 ? 0 : (e < 8 ? 1 : 2);
    std::array<int, 2> f{};
    int n = 0;
    for (int axis = 0; axis < 3; ++axis)
      if (axis != along) f[static_cast<std::size_t>(n++)] = axis * 2 + ((a >> axis) & 1);
    return f;
  }

  // Triangulates a loop with no diagonal between two vertices that lie on a common face:
  // such a diagonal would lie in the face, where the cube beyond could draw it too.
  static void triangulate(const std::vector<int>& loop, std::vector<std::array<std::uint8_t, 3>>& out) {
    const int n = static_cast<int>(loop.size());
    std::vector<int> p;  // the loop, rotated so that side (0, n-1) is the root
    auto allowed = [&](int i, int j) {
      if (j - i == 1 || (i == 0 && j == n - 1)) return true;  // a loop edge
      const auto fi = edge_faces(p[static_cast<std::size_t>(i)]);
      const auto fj = edge_faces(p[static_cast<std::size_t>(j)]);
      return fi[0] != fj[0] && fi[0] != fj[1] && fi[1] != fj[0] && fi[1] != fj[1];
    };
    auto corner = [&](int i) { return static_cast<std::uint8_t>(p[static_cast<std::size_t>(i)]); };
    std::vector<std::array<std::uint8_t, 3>> tri;
    // solve(i, j): triangulates the sub-polygon i, i+1, ..., j, whose side (i, j) is usable.
    std::function<bool(int, int)> solve = [&](int i, int j) -> bool {
      if (j - i < 2) return true;
      for (int k = i + 1; k < j; ++k) {
        if (!allowed(i, k) || !allowed(k, j)) continue;
        const std::size_t mark = tri.size();
        tri.push_back({corner(i), corner(k), corner(j)});
        if (solve(i, k) && solve(k, j)) return true;
        tri.resize(mark);
      }
      return false;
    };
    for (int r = 0; r < n; ++r) {
      p.assign(loop.begin() + r, loop.end());
      p.insert(p.end(), loop.begin(), loop.begin() + r);
      tri.clear();
      if (solve(0, n - 1)) {
        out.insert(out.end(), tri.begin(), tri.end());
        return;
      }
    }
    ++unsolved();  // none found (counted; tests check it stays 0): fan from the first corner
    p = loop;
    for (int k = 1; k + 1 < n; ++k) out.push_back({corner(0), corner(k), corner(k + 1)});
  }
  static int& unsolved() {
    static int count = 0;
    return count;
  }

  // Reverses the loop unless its (Newell) normal points from inside to outside corners.
  template <class Inside>
  static void orient(std::vector<int>& loop, Inside inside) {
    std::array<double, 3> n{0, 0, 0}, out{0, 0, 0};
    std::vector<std::array<double, 3>> p;
    for (int e : loop) {
      int a, b;
      edge_corners(e, a, b);
      const auto pa = corner_pos(a), pb = corner_pos(b);
      p.push_back({(pa[0] + pb[0]) / 2, (pa[1] + pb[1]) / 2, (pa[2] + pb[2]) / 2});
      const double s = inside(a) ? 1.0 : -1.0;  // direction from the inside end to the outside end
      for (int d = 0; d < 3; ++d) out[static_cast<std::size_t>(d)] += s * (pb[static_cast<std::size_t>(d)] - pa[static_cast<std::size_t>(d)]);
    }
    for (std::size_t k = 0; k < p.size(); ++k) {
      const auto& c = p[k];
      const auto& d = p[(k + 1) % p.size()];
      n[0] += (c[1] - d[1]) * (c[2] + d[2]);
      n[1] += (c[2] - d[2]) * (c[0] + d[0]);
      n[2] += (c[0] - d[0]) * (c[1] + d[1]);
    }
    if (n[0] * out[0] + n[1] * out[1] + n[2] * out[2] < 0) std::reverse(loop.begin(), loop.end());
  }
};

const CaseTable& case_table() {
  static const CaseTable table;
  return table;
}

inline bool is_inside(float v, float level) { return v >= level; }  // NaN: outside

// Rows of the volume and their place in the output.
struct RowCounts {
  std::vector<std::uint32_t> cx, cy, cz, tris;  // crossings per row by edge axis; triangles per cube row
};

// The first vertex index of each edge row that cube row (j, k) touches: x-edges of rows
// (j + dy, k + dz) at [dy + 2 dz], y-edges of rows (j, k + dz), z-edges of rows (j + dy, k).
struct EdgeBases {
  std::uint64_t x[4], y[2], z[2];
};
EdgeBases edge_bases(int j, int k, int ny, const std::vector<std::uint64_t>& base_x, const RowCounts& rc) {
  const auto row = [&](int jj, int kk) {
    return static_cast<std::size_t>(kk) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(jj);
  };
  EdgeBases b{};
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy) b.x[dy + 2 * dz] = base_x[row(j + dy, k + dz)];
  for (int dz = 0; dz < 2; ++dz) {
    const std::size_t rr = row(j, k + dz);
    b.y[dz] = base_x[rr] + rc.cx[rr];
  }
  for (int dy = 0; dy < 2; ++dy) {
    const std::size_t rr = row(j + dy, k);
    b.z[dy] = base_x[rr] + rc.cx[rr] + rc.cy[rr];
  }
  return b;
}

struct Extractor {
  const Volume& v;
  const ExtractOptions& opt;
  const float level;
  const int nx, ny, nz;
  std::array<double, 9> lin{};   // affine's linear part
  std::array<double, 9> ninv{};  // inverse transpose, for normals
  std::array<double, 3> trans{};
  bool flip = false;             // the affine mirrors space: reverse the winding
  int shift = 0;                 // added to voxel indices before the affine (a padded copy: -1)

  Extractor(const Volume& vol, const ExtractOptions& o, int index_shift = 0)
      : v(vol), opt(o), level(o.level), nx(vol.nx), ny(vol.ny), nz(vol.nz), shift(index_shift) {
    const auto& a = v.affine;
    if (opt.voxel_coords) {
      lin = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    } else {
      lin = {a[0], a[1], a[2], a[4], a[5], a[6], a[8], a[9], a[10]};
      trans = {a[3], a[7], a[11]};
    }
    const auto& m = lin;
    const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                       m[2] * (m[3] * m[7] - m[4] * m[6]);
    flip = det < 0;
    // Cofactor matrix = det * inverse transpose; the scale does not matter for normals.
    ninv = {m[4] * m[8] - m[5] * m[7], m[5] * m[6] - m[3] * m[8], m[3] * m[7] - m[4] * m[6],
            m[2] * m[7] - m[1] * m[8], m[0] * m[8] - m[2] * m[6], m[1] * m[6] - m[0] * m[7],
            m[1] * m[5] - m[2] * m[4], m[2] * m[3] - m[0] * m[5], m[0] * m[4] - m[1] * m[3]};
    if (det < 0)
      for (double& x : ninv) x = -x;
  }

  float at(int i, int j, int k) const { return v.at(i, j, k); }
  bool in(int i, int j, int k) const { return is_inside(at(i, j, k), level); }
  bool cross_x(int i, int j, int k) const { return i + 1 < nx && in(i, j, k) != in(i + 1, j, k); }
  bool cross_y(int i, int j, int k) const { return j + 1 < ny && in(i, j, k) != in(i, j + 1, k); }
  bool cross_z(int i, int j, int k) const { return k + 1 < nz && in(i, j, k) != in(i, j, k + 1); }

  int config(int i, int j, int k) const {
    int c = 0;
    for (int corner = 0; corner < 8; ++corner)
      c |= static_cast<int>(in(i + (corner & 1), j + ((corner >> 1) & 1), k + ((corner >> 2) & 1))) << corner;
    return c;
  }

  void count_row(int j, int k, RowCounts& rc) const {
    const std::size_t r = static_cast<std::size_t>(k) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(j);
    std::uint32_t cx = 0, cy = 0, cz = 0, t = 0;
    for (int i = 0; i < nx; ++i) {
      cx += cross_x(i, j, k);
      cy += cross_y(i, j, k);
      cz += cross_z(i, j, k);
    }
    if (j + 1 < ny && k + 1 < nz) {
      const auto& table = case_table();
      for (int i = 0; i + 1 < nx; ++i) t += static_cast<std::uint32_t>(table.tris[static_cast<std::size_t>(config(i, j, k))].size());
    }
    rc.cx[r] = cx;
    rc.cy[r] = cy;
    rc.cz[r] = cz;
    rc.tris[r] = t;
  }

  // Value gradient at a voxel (central differences, one-sided at the borders; NaN neighbours
  // count as the level).
  std::array<double, 3> gradient(int i, int j, int k) const {
    auto val = [&](int a, int b, int c) {
      const float x = at(a, b, c);
      return std::isfinite(x) ? static_cast<double>(x) : static_cast<double>(level);
    };
    std::array<double, 3> g{};
    const int p[3] = {i, j, k};
    const int n[3] = {nx, ny, nz};
    for (int d = 0; d < 3; ++d) {
      int lo[3] = {i, j, k}, hi[3] = {i, j, k};
      if (p[d] > 0) --lo[d];
      if (p[d] + 1 < n[d]) ++hi[d];
      const int span = hi[d] - lo[d];
      g[static_cast<std::size_t>(d)] = span > 0 ? (val(hi[0], hi[1], hi[2]) - val(lo[0], lo[1], lo[2])) / span : 0.0;
    }
    return g;
  }

  // The vertex on the edge from voxel (i,j,k) one step along `axis`.
  void make_vertex(int i, int j, int k, int axis, std::array<float, 3>& pos, std::array<float, 3>& nrm) const {
    const int i2 = i + (axis == 0), j2 = j + (axis == 1), k2 = k + (axis == 2);
    const float a = at(i, j, k), b = at(i2, j2, k2);
    double t = 0.5;
    if (opt.interpolate && std::isfinite(a) && std::isfinite(b) && a != b) {
      // Kept off the corners, so that a level equal to voxel values never puts two
      // vertices at one point (no zero-area triangles).
      t = std::clamp((static_cast<double>(level) - a) / (static_cast<double>(b) - a), 1e-3, 1.0 - 1e-3);
    }
    double p[3] = {static_cast<double>(i + shift), static_cast<double>(j + shift),
                   static_cast<double>(k + shift)};
    p[axis] += t;
    for (int r = 0; r < 3; ++r) {
      pos[static_cast<std::size_t>(r)] = static_cast<float>(lin[static_cast<std::size_t>(r * 3)] * p[0] + lin[static_cast<std::size_t>(r * 3 + 1)] * p[1] +
                                                            lin[static_cast<std::size_t>(r * 3 + 2)] * p[2] + trans[static_cast<std::size_t>(r)]);
    }
    const auto ga = gradient(i, j, k), gb = gradient(i2, j2, k2);
    double g[3];
    for (int d = 0; d < 3; ++d) g[d] = -(ga[static_cast<std::size_t>(d)] + t * (gb[static_cast<std::size_t>(d)] - ga[static_cast<std::size_t>(d)]));  // outward: towards lower values
    double n[3];
    for (int r = 0; r < 3; ++r) n[r] = ninv[static_cast<std::size_t>(r * 3)] * g[0] + ninv[static_cast<std::size_t>(r * 3 + 1)] * g[1] + ninv[static_cast<std::size_t>(r * 3 + 2)] * g[2];
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int r = 0; r < 3; ++r) nrm[static_cast<std::size_t>(r)] = len > 0 ? static_cast<float>(n[r] / len) : 0.0f;
  }

  // Pass 2 for row (j, k): its vertices, then the triangles of cube row (j, k).
  void emit_row(int j, int k, const std::vector<std::uint64_t>& base_x, const std::vector<std::uint64_t>& tri_base,
                const RowCounts& rc, Mesh& m) const {
    const auto row = [&](int jj, int kk) {
      return static_cast<std::size_t>(kk) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(jj);
    };
    const std::size_t r = row(j, k);
    std::uint64_t vx = base_x[r], vy = vx + rc.cx[r], vz = vy + rc.cy[r];
    for (int i = 0; i < nx; ++i) {
      if (cross_x(i, j, k)) make_vertex(i, j, k, 0, m.positions[vx], m.normals[vx]), ++vx;
    }
    for (int i = 0; i < nx; ++i) {
      if (cross_y(i, j, k)) make_vertex(i, j, k, 1, m.positions[vy], m.normals[vy]), ++vy;
    }
    for (int i = 0; i < nx; ++i) {
      if (cross_z(i, j, k)) make_vertex(i, j, k, 2, m.positions[vz], m.normals[vz]), ++vz;
    }
    if (j + 1 >= ny || k + 1 >= nz) return;
    // Running counts of crossings before i on the rows the cube row touches.
    const EdgeBases eb = edge_bases(j, k, ny, base_x, rc);
    const std::uint64_t *xb = eb.x, *yb = eb.y, *zb = eb.z;
    std::uint64_t xc[4] = {}, yc[2] = {}, zc[2] = {};
    const auto& table = case_table();
    std::uint64_t t_out = tri_base[r];
    for (int i = 0; i + 1 < nx; ++i) {
      const int c = config(i, j, k);
      const auto& tris = table.tris[static_cast<std::size_t>(c)];
      if (!tris.empty()) {
        std::uint32_t idx[12];
        for (int e = 0; e < 12; ++e) {
          if (e < 4) {
            idx[e] = static_cast<std::uint32_t>(xb[e] + xc[e]);
          } else if (e < 8) {
            const int dx = (e - 4) & 1, dz = (e - 4) >> 1;
            idx[e] = static_cast<std::uint32_t>(yb[dz] + yc[dz] + (dx ? cross_y(i, j, k + dz) : 0));
          } else {
            const int dx = (e - 8) & 1, dy = (e - 8) >> 1;
            idx[e] = static_cast<std::uint32_t>(zb[dy] + zc[dy] + (dx ? cross_z(i, j + dy, k) : 0));
          }
        }
        for (const auto& t : tris) {
          auto& out = m.triangles[t_out++];
          out = {idx[t[0]], idx[t[1]], idx[t[2]]};
          if (flip) std::swap(out[1], out[2]);
        }
      }
      for (int dz = 0; dz < 2; ++dz)
        for (int dy = 0; dy < 2; ++dy) xc[dy + 2 * dz] += cross_x(i, j + dy, k + dz);
      for (int dz = 0; dz < 2; ++dz) yc[dz] += cross_y(i, j, k + dz);
      for (int dy = 0; dy < 2; ++dy) zc[dy] += cross_z(i, j + dy, k);
    }
  }
};

// ---- the fast path: inside flags as bit planes ---------------------------------------------
// One bit per voxel, 64 to a word, one run of words per row. Crossing edges of a row are
// then XORs of bit rows (x: a row against itself shifted by one; y and z: against the next
// row), counted with popcount; a cube can only hold surface where one of its four rows
// differs, which skips empty space a word at a time. Vertex indices are row bases plus
// popcounts of the crossings before them. The arithmetic per vertex and triangle is the
// reference's (Extractor::make_vertex, the same case table), so the meshes are identical.
struct BitPlanes {
  int words = 0;
  int nx = 0, ny = 0, nz = 0;
  std::vector<std::uint64_t> bits;  // rows * words
  const std::uint64_t* row(int j, int k) const {
    return bits.data() + (static_cast<std::size_t>(k) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(j)) *
                             static_cast<std::size_t>(words);
  }
};

inline bool bit(const std::uint64_t* r, int i) { return (r[i >> 6] >> (i & 63)) & 1u; }
// Word w of the row shifted down by one voxel (bit i = voxel i + 1).
inline std::uint64_t shr1(const std::uint64_t* r, int w, int words) {
  return (r[w] >> 1) | (w + 1 < words ? r[w + 1] << 63 : 0);
}
inline std::uint64_t low_mask(int b) { return b == 0 ? 0 : (~std::uint64_t{0} >> (64 - b)); }

struct FastRows {
  const Extractor& ex;
  const BitPlanes& bp;
  std::uint64_t last_x_mask;  // valid x-edge bits of the last word (voxels i < nx - 1)

  FastRows(const Extractor& e, const BitPlanes& b) : ex(e), bp(b) {
    const int valid = (b.nx - 1) - 64 * (b.words - 1);  // x-edges in the last word
    last_x_mask = valid <= 0 ? 0 : low_mask(valid);
  }

  std::uint64_t xmask(const std::uint64_t* r, int w) const {
    const std::uint64_t m = r[w] ^ shr1(r, w, bp.words);
    if (w + 1 < bp.words) return m;
    return m & last_x_mask;
  }
  // Crossings in word w of row (j, k): along x, y (to j+1), z (to k+1).
  std::uint64_t ymask(int j, int k, int w) const { return j + 1 < bp.ny ? bp.row(j, k)[w] ^ bp.row(j + 1, k)[w] : 0; }
  std::uint64_t zmask(int j, int k, int w) const { return k + 1 < bp.nz ? bp.row(j, k)[w] ^ bp.row(j, k + 1)[w] : 0; }

  // Cubes of cube row (j, k) that are neither all inside nor all outside, in word w.
  std::uint64_t active(const std::uint64_t* r00, const std::uint64_t* r10, const std::uint64_t* r01,
                       const std::uint64_t* r11, int w) const {
    // Bit i: a corner at i (d) or at i + 1 (d_next) differs from corner 0, or the two
    // corners of row (j, k) differ.
    const std::uint64_t d = (r00[w] ^ r10[w]) | (r00[w] ^ r01[w]) | (r00[w] ^ r11[w]);
    const std::uint64_t d_next = (shr1(r00, w, bp.words) ^ shr1(r10, w, bp.words)) |
                                 (shr1(r00, w, bp.words) ^ shr1(r01, w, bp.words)) |
                                 (shr1(r00, w, bp.words) ^ shr1(r11, w, bp.words));
    std::uint64_t a = d | d_next | (r00[w] ^ shr1(r00, w, bp.words));
    return w + 1 < bp.words ? a : a & last_x_mask;  // cubes i < nx - 1
  }

  [[gnu::always_inline]] inline void count_row(int j, int k, RowCounts& rc) const {
    const std::size_t r = static_cast<std::size_t>(k) * static_cast<std::size_t>(bp.ny) + static_cast<std::size_t>(j);
    const std::uint64_t* r00 = bp.row(j, k);
    std::uint32_t cx = 0, cy = 0, cz = 0, t = 0;
    for (int w = 0; w < bp.words; ++w) {
      cx += static_cast<std::uint32_t>(std::popcount(xmask(r00, w)));
      cy += static_cast<std::uint32_t>(std::popcount(ymask(j, k, w)));
      cz += static_cast<std::uint32_t>(std::popcount(zmask(j, k, w)));
    }
    if (j + 1 < bp.ny && k + 1 < bp.nz) {
      const std::uint64_t *r10 = bp.row(j + 1, k), *r01 = bp.row(j, k + 1), *r11 = bp.row(j + 1, k + 1);
      const auto& counts = tri_counts();
      for (int w = 0; w < bp.words; ++w) {
        for (std::uint64_t a = active(r00, r10, r01, r11, w); a; a &= a - 1) {
          const int i = 64 * w + std::countr_zero(a);
          t += counts[static_cast<std::size_t>(config(r00, r10, r01, r11, i))];
        }
      }
    }
    rc.cx[r] = cx;
    rc.cy[r] = cy;
    rc.cz[r] = cz;
    rc.tris[r] = t;
  }

  static int config(const std::uint64_t* r00, const std::uint64_t* r10, const std::uint64_t* r01,
                    const std::uint64_t* r11, int i) {
    return bit(r00, i) | bit(r00, i + 1) << 1 | bit(r10, i) << 2 | bit(r10, i + 1) << 3 | bit(r01, i) << 4 |
           bit(r01, i + 1) << 5 | bit(r11, i) << 6 | bit(r11, i + 1) << 7;
  }

  static const std::array<std::uint8_t, 256>& tri_counts() {
    static const std::array<std::uint8_t, 256> c = [] {
      std::array<std::uint8_t, 256> a{};
      for (int k = 0; k < 256; ++k) a[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(case_table().tris[static_cast<std::size_t>(k)].size());
      return a;
    }();
    return c;
  }

  // Per-word prefix counts of a crossing mask, for rank().
  template <class Mask>
  static void prefix(int words, Mask mask, std::uint32_t* pre) {
    std::uint32_t s = 0;
    for (int w = 0; w < words; ++w) {
      pre[w] = s;
      s += static_cast<std::uint32_t>(std::popcount(mask(w)));
    }
  }
  template <class Mask>
  static std::uint32_t rank(Mask mask, const std::uint32_t* pre, int i) {
    return pre[i >> 6] + static_cast<std::uint32_t>(std::popcount(mask(i >> 6) & low_mask(i & 63)));
  }

  [[gnu::always_inline]] inline void emit_row(int j, int k, const std::vector<std::uint64_t>& base_x, const std::vector<std::uint64_t>& tri_base,
                const RowCounts& rc, Mesh& m) const {
    const int ny = bp.ny, nz = bp.nz, words = bp.words;
    const auto row = [&](int jj, int kk) {
      return static_cast<std::size_t>(kk) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(jj);
    };
    const std::size_t r = row(j, k);
    const std::uint64_t* r00 = bp.row(j, k);
    std::uint64_t vx = base_x[r], vy = vx + rc.cx[r], vz = vy + rc.cy[r];
    for (int w = 0; w < words; ++w)
      for (std::uint64_t a = xmask(r00, w); a; a &= a - 1, ++vx)
        ex.make_vertex(64 * w + std::countr_zero(a), j, k, 0, m.positions[vx], m.normals[vx]);
    for (int w = 0; w < words; ++w)
      for (std::uint64_t a = ymask(j, k, w); a; a &= a - 1, ++vy)
        ex.make_vertex(64 * w + std::countr_zero(a), j, k, 1, m.positions[vy], m.normals[vy]);
    for (int w = 0; w < words; ++w)
      for (std::uint64_t a = zmask(j, k, w); a; a &= a - 1, ++vz)
        ex.make_vertex(64 * w + std::countr_zero(a), j, k, 2, m.positions[vz], m.normals[vz]);
    if (j + 1 >= ny || k + 1 >= nz) return;
    const std::uint64_t *r10 = bp.row(j + 1, k), *r01 = bp.row(j, k + 1), *r11 = bp.row(j + 1, k + 1);
    // The eight rows of edges this cube row touches, their masks, bases and prefixes.
    const std::uint64_t* xr[4] = {r00, r10, r01, r11};  // x-edges at (dy, dz) = e
    const EdgeBases eb = edge_bases(j, k, ny, base_x, rc);
    const std::uint64_t *xb = eb.x, *yb = eb.y, *zb = eb.z;
    std::vector<std::uint32_t> pre(static_cast<std::size_t>(8 * words));
    auto xm = [&](int e) { return [&, e](int w) { return xmask(xr[e], w); }; };
    auto ym = [&](int dz) { return [&, dz](int w) { return ymask(j, k + dz, w); }; };
    auto zm = [&](int dy) { return [&, dy](int w) { return zmask(j + dy, k, w); }; };
    for (int e = 0; e < 4; ++e) prefix(words, xm(e), &pre[static_cast<std::size_t>(e * words)]);
    for (int d = 0; d < 2; ++d) prefix(words, ym(d), &pre[static_cast<std::size_t>((4 + d) * words)]);
    for (int d = 0; d < 2; ++d) prefix(words, zm(d), &pre[static_cast<std::size_t>((6 + d) * words)]);
    const auto& table = case_table();
    std::uint64_t t_out = tri_base[r];
    for (int w = 0; w < words; ++w) {
      for (std::uint64_t a = active(r00, r10, r01, r11, w); a; a &= a - 1) {
        const int i = 64 * w + std::countr_zero(a);
        const auto& tris = table.tris[static_cast<std::size_t>(config(r00, r10, r01, r11, i))];
        if (tris.empty()) continue;
        std::uint32_t idx[12];
        for (int e = 0; e < 4; ++e)
          idx[e] = static_cast<std::uint32_t>(xb[e] + rank(xm(e), &pre[static_cast<std::size_t>(e * words)], i));
        for (int e = 4; e < 8; ++e) {
          const int dx = (e - 4) & 1, dz = (e - 4) >> 1;
          idx[e] = static_cast<std::uint32_t>(yb[dz] + rank(ym(dz), &pre[static_cast<std::size_t>((4 + dz) * words)], i + dx));
        }
        for (int e = 8; e < 12; ++e) {
          const int dx = (e - 8) & 1, dy = (e - 8) >> 1;
          idx[e] = static_cast<std::uint32_t>(zb[dy] + rank(zm(dy), &pre[static_cast<std::size_t>((6 + dy) * words)], i + dx));
        }
        for (const auto& t : tris) {
          auto& out = m.triangles[t_out++];
          out = {idx[t[0]], idx[t[1]], idx[t[2]]};
          if (ex.flip) std::swap(out[1], out[2]);
        }
      }
    }
  }
};

// The fast path again, compiled for CPUs with the POPCNT instruction (every x86-64 since
// about 2008, but not Debian's baseline): the row functions are inlined into these, so
// their popcounts become one instruction instead of a libgcc call. Chosen at run time.
#if defined(__x86_64__) && !defined(__clang__)
#define SPATIA_POPCNT_TARGET __attribute__((target("popcnt")))
#else
#define SPATIA_POPCNT_TARGET
#endif
SPATIA_POPCNT_TARGET void count_row_popcnt(const FastRows& f, int j, int k, RowCounts& rc) { f.count_row(j, k, rc); }
SPATIA_POPCNT_TARGET void emit_row_popcnt(const FastRows& f, int j, int k, const std::vector<std::uint64_t>& base_x,
                                          const std::vector<std::uint64_t>& tri_base, const RowCounts& rc, Mesh& m) {
  f.emit_row(j, k, base_x, tri_base, rc, m);
}
void count_row_plain(const FastRows& f, int j, int k, RowCounts& rc) { f.count_row(j, k, rc); }
void emit_row_plain(const FastRows& f, int j, int k, const std::vector<std::uint64_t>& base_x,
                    const std::vector<std::uint64_t>& tri_base, const RowCounts& rc, Mesh& m) {
  f.emit_row(j, k, base_x, tri_base, rc, m);
}
bool cpu_has_popcnt() {
#if defined(__x86_64__) && !defined(__clang__)
  static const bool has = __builtin_cpu_supports("popcnt");
  return has;
#else
  return false;
#endif
}

// Has the kernel fault [p, p + bytes) in now, in one call (a hint; kernels without
// MADV_POPULATE_WRITE ignore it). The mesh arrays come from detail::big_alloc, already
// marked for huge pages, so this is a few dozen huge pages instead of tens of thousands of
// page faults taken one at a time by the threads that write them (a fresh ch2better mesh on
// 2 threads: 0.093 s with both, 0.24 s with neither).
void prefault(void* p, std::size_t bytes) {
#ifdef MADV_POPULATE_WRITE
  const std::uintptr_t page = std::uintptr_t{2} << 20;
  const auto b = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t lo = (b + page - 1) & ~(page - 1);
  const std::uintptr_t hi = (b + bytes) & ~(page - 1);
  if (hi > lo) (void)madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_POPULATE_WRITE);
#else
  (void)p, (void)bytes;
#endif
}

// Runs fn(row) for rows [0, rows) on the pool, in batches so that progress can be reported
// from the calling thread between them.
template <class F>
void for_rows(std::size_t rows, ThreadPool& pool, const std::function<void(double)>& progress, double p0,
              double p1, F&& fn) {
  const std::size_t batch = std::max<std::size_t>(rows / 10, 256);
  for (std::size_t b = 0; b < rows; b += batch) {
    const std::size_t e = std::min(rows, b + batch);
    pool.parallel_for(e - b, 16, [&](std::size_t s, std::size_t t, std::size_t) {
      for (std::size_t r = b + s; r < b + t; ++r) fn(r);
    });
    if (progress) progress(p0 + (p1 - p0) * static_cast<double>(e) / static_cast<double>(rows));
  }
}

}  // namespace

namespace detail {
int case_table_fallbacks() {
  (void)case_table();
  return CaseTable::unsolved();
}
std::size_t case_triangle_count(int config) { return case_table().tris[static_cast<std::size_t>(config & 255)].size(); }
}  // namespace detail

Result<float> level_from_normalized(const Volume& v, double level255) {
  if (!(level255 >= 0.0 && level255 <= 255.0)) {
    return invalid_input(fmt::format("normalised level {} must be in 0..255", level255));
  }
  if (!(v.max_value > 0.0f)) {
    return invalid_input(fmt::format("the volume's maximum is {}: nothing to normalise by", v.max_value));
  }
  return static_cast<float>(level255 / 255.0 * v.max_value);
}

namespace {
Status extract_grid(const Volume& v, const ExtractOptions& opt, ThreadPool& pool, bool reference,
                    int shift, Mesh& m);

Status extract(const Volume& v, const ExtractOptions& opt, ThreadPool& pool, bool reference, Mesh& m) {
  if (!opt.close_borders) return extract_grid(v, opt, pool, reference, 0, m);
  m.positions.clear();
  m.normals.clear();
  m.triangles.clear();
  if (v.nx < 1 || v.ny < 1 || v.nz < 1 || v.data.size() != v.voxels()) {
    return invalid_input("volume: dimensions and data do not agree");
  }
  // One voxel of the volume's minimum on every side (outside, since the level must exceed
  // it), extracted with indices shifted back by one: the surface is capped where it met the
  // border, less than a voxel outside it, and is the same elsewhere.
  Volume padded;
  padded.nx = v.nx + 2;
  padded.ny = v.ny + 2;
  padded.nz = v.nz + 2;
  padded.affine = v.affine;
  padded.spacing = v.spacing;
  padded.min_value = v.min_value;
  padded.max_value = v.max_value;
  padded.nan_count = v.nan_count;
  if (padded.voxels() > (std::size_t{1} << 62) / sizeof(float)) return invalid_input("volume too large to pad");
  padded.data.resize(padded.voxels());
  std::fill(padded.data.begin(), padded.data.end(), v.min_value);
  const auto px = static_cast<std::size_t>(padded.nx), py = static_cast<std::size_t>(padded.ny);
  for (int k = 0; k < v.nz; ++k) {
    for (int j = 0; j < v.ny; ++j) {
      const float* in = v.data.data() + (static_cast<std::size_t>(k) * static_cast<std::size_t>(v.ny) +
                                         static_cast<std::size_t>(j)) * static_cast<std::size_t>(v.nx);
      float* out = padded.data.data() + ((static_cast<std::size_t>(k) + 1) * py + static_cast<std::size_t>(j) + 1) * px + 1;
      std::copy(in, in + v.nx, out);
    }
  }
  return extract_grid(padded, opt, pool, reference, -1, m);
}

Status extract_grid(const Volume& v, const ExtractOptions& opt, ThreadPool& pool, bool reference,
                    int shift, Mesh& m) {
  m.positions.clear();
  m.normals.clear();
  m.triangles.clear();
  if (v.nx < 1 || v.ny < 1 || v.nz < 1 || v.data.size() != v.voxels()) {
    return invalid_input("volume: dimensions and data do not agree");
  }
  if (!std::isfinite(opt.level)) return invalid_input("level must be finite");
  if (v.nan_count == v.voxels()) return invalid_input("the volume has no finite voxel");
  if (opt.level <= v.min_value || opt.level > v.max_value) {
    return invalid_input(fmt::format(
        "level {} is outside the volume's range ({}, {}]: the surface would be empty (a voxel is "
        "inside when its value is >= the level)",
        opt.level, v.min_value, v.max_value));
  }
  Extractor ex(v, opt, shift);
  const std::size_t rows = static_cast<std::size_t>(v.ny) * static_cast<std::size_t>(v.nz);
  RowCounts rc;
  rc.cx.resize(rows);
  rc.cy.resize(rows);
  rc.cz.resize(rows);
  rc.tris.resize(rows);
  (void)FastRows::tri_counts();  // built once (with the case table), before the threads need them
  BitPlanes bp;
  bp.nx = v.nx;
  bp.ny = v.ny;
  bp.nz = v.nz;
  bp.words = (v.nx + 63) / 64;
  if (!reference) {
    bp.bits.assign(rows * static_cast<std::size_t>(bp.words), 0);
    for_rows(rows, pool, {}, 0.0, 0.0, [&](std::size_t r) {
      std::uint64_t* out = bp.bits.data() + r * static_cast<std::size_t>(bp.words);
      const float* in = v.data.data() + r * static_cast<std::size_t>(v.nx);
      for (int i = 0; i < v.nx; ++i)
        out[i >> 6] |= static_cast<std::uint64_t>(is_inside(in[i], opt.level)) << (i & 63);
    });
  }
  const FastRows fast(ex, bp);
  const bool popcnt = cpu_has_popcnt();
  auto jk = [&](std::size_t r, int& j, int& k) {
    j = static_cast<int>(r % static_cast<std::size_t>(v.ny));
    k = static_cast<int>(r / static_cast<std::size_t>(v.ny));
  };
  for_rows(rows, pool, opt.progress, 0.0, 0.3, [&](std::size_t r) {
    int j, k;
    jk(r, j, k);
    if (reference) {
      ex.count_row(j, k, rc);
    } else {
      (popcnt ? count_row_popcnt : count_row_plain)(fast, j, k, rc);
    }
  });
  std::vector<std::uint64_t> base(rows), tri_base(rows);
  std::uint64_t nv = 0, nt = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    base[r] = nv;
    tri_base[r] = nt;
    nv += static_cast<std::uint64_t>(rc.cx[r]) + rc.cy[r] + rc.cz[r];
    nt += rc.tris[r];
  }
  if (nv > 0xffffffffull) {
    return Error{ErrorCode::resource, fmt::format("the surface has {} vertices, more than 32-bit indices hold", nv)};
  }
  m.positions.resize(nv);
  m.normals.resize(nv);
  m.triangles.resize(nt);
  prefault(m.positions.data(), nv * sizeof(m.positions[0]));
  prefault(m.normals.data(), nv * sizeof(m.normals[0]));
  prefault(m.triangles.data(), nt * sizeof(m.triangles[0]));
  for_rows(rows, pool, opt.progress, 0.3, 1.0, [&](std::size_t r) {
    int j, k;
    jk(r, j, k);
    if (reference) {
      ex.emit_row(j, k, base, tri_base, rc, m);
    } else {
      (popcnt ? emit_row_popcnt : emit_row_plain)(fast, j, k, base, tri_base, rc, m);
    }
  });
  // Where the gradient vanishes (flat plateaus), take the normal from the faces around.
  std::vector<std::array<double, 3>> acc;
  for (std::size_t i = 0; i < m.normals.size(); ++i) {
    const auto& n = m.normals[i];
    if (n[0] != 0.0f || n[1] != 0.0f || n[2] != 0.0f) continue;
    if (acc.empty()) {
      acc.assign(m.positions.size(), {0, 0, 0});
      for (const auto& t : m.triangles) {
        const auto& a = m.positions[t[0]];
        const auto& b = m.positions[t[1]];
        const auto& c = m.positions[t[2]];
        const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const std::array<double, 3> fn{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        for (auto vi : t)
          for (int d = 0; d < 3; ++d) acc[vi][static_cast<std::size_t>(d)] += fn[static_cast<std::size_t>(d)];
      }
    }
    const auto& s = acc[i];
    const double len = std::sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    if (len > 0) m.normals[i] = {static_cast<float>(s[0] / len), static_cast<float>(s[1] / len), static_cast<float>(s[2] / len)};
  }
  return {};
}
}  // namespace

Status extract_isosurface(const Volume& v, const ExtractOptions& opt, ThreadPool& pool, Mesh& out) {
  return extract(v, opt, pool, false, out);
}

Result<Mesh> extract_isosurface(const Volume& v, const ExtractOptions& opt, ThreadPool& pool) {
  Mesh m;
  if (Status s = extract(v, opt, pool, false, m); !s) return s.error();
  return m;
}

namespace detail {
Result<Mesh> extract_isosurface_reference(const Volume& v, const ExtractOptions& opt, ThreadPool& pool) {
  Mesh m;
  if (Status s = extract(v, opt, pool, true, m); !s) return s.error();
  return m;
}
}  // namespace detail

}  // namespace spatia::iso
