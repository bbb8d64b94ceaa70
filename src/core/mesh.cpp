#include "spatia/core/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace spatia {

namespace detail {

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer)
#define SPATIA_HEAP_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define SPATIA_HEAP_SANITIZED 1
#endif

// Under ASan the blocks stay on the heap, where overruns are caught.
#if defined(__linux__) && !defined(SPATIA_HEAP_SANITIZED)
namespace {
constexpr std::size_t kHuge = std::size_t{2} << 20;
std::size_t mapped_size(std::size_t bytes) { return (bytes + kHuge - 1) & ~(kHuge - 1); }
}  // namespace

void* big_alloc(std::size_t bytes) {
  // Map one huge page more than needed and trim both ends to a 2 MiB boundary.
  const std::size_t size = mapped_size(bytes);
  void* raw = mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  const auto b = reinterpret_cast<std::uintptr_t>(raw);
  const std::uintptr_t aligned = (b + kHuge - 1) & ~(kHuge - 1);
  if (aligned > b) munmap(raw, aligned - b);
  const std::uintptr_t end = b + size + kHuge;
  if (end > aligned + size) munmap(reinterpret_cast<void*>(aligned + size), end - (aligned + size));
  (void)madvise(reinterpret_cast<void*>(aligned), size, MADV_HUGEPAGE);  // a hint only
  return reinterpret_cast<void*>(aligned);
}

void big_free(void* p, std::size_t bytes) noexcept {
  if (p) munmap(p, mapped_size(bytes));
}
#else
void* big_alloc(std::size_t bytes) { return ::operator new(bytes); }
void big_free(void* p, std::size_t) noexcept { ::operator delete(p); }
#endif

}  // namespace detail

MeshStats mesh_stats(const Mesh& m) {
  MeshStats s;
  s.triangles = m.triangles.size();
  // Directed edges (a, b) as 64-bit keys; sorting groups each undirected edge.
  std::vector<std::uint64_t> keys;
  keys.reserve(m.triangles.size() * 3);
  std::vector<char> used(m.positions.size(), 0);
  for (const auto& t : m.triangles) {
    const auto& a = m.positions[t[0]];
    const auto& b = m.positions[t[1]];
    const auto& c = m.positions[t[2]];
    const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    const double cx = uy * vz - uz * vy, cy = uz * vx - ux * vz, cz = ux * vy - uy * vx;
    const double area = 0.5 * std::sqrt(cx * cx + cy * cy + cz * cz);
    s.area += area;
    // Volume of the tetrahedron (origin, a, b, c) = a . (b x c) / 6.
    s.volume += (static_cast<double>(a[0]) * (static_cast<double>(b[1]) * c[2] - static_cast<double>(b[2]) * c[1]) +
                 static_cast<double>(a[1]) * (static_cast<double>(b[2]) * c[0] - static_cast<double>(b[0]) * c[2]) +
                 static_cast<double>(a[2]) * (static_cast<double>(b[0]) * c[1] - static_cast<double>(b[1]) * c[0])) /
                6.0;
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !(area > 0.0)) ++s.degenerate_triangles;
    for (int e = 0; e < 3; ++e) {
      const std::uint64_t p = t[static_cast<std::size_t>(e)];
      const std::uint64_t q = t[static_cast<std::size_t>((e + 1) % 3)];
      keys.push_back(std::min(p, q) << 33 | std::max(p, q) << 1 | (p < q ? 0 : 1));
      used[p] = 1;
    }
  }
  s.vertices = static_cast<std::size_t>(std::count(used.begin(), used.end(), 1));
  std::sort(keys.begin(), keys.end());
  for (std::size_t i = 0; i < keys.size();) {
    std::size_t j = i;
    int forward = 0, backward = 0;
    while (j < keys.size() && (keys[j] >> 1) == (keys[i] >> 1)) {
      (keys[j] & 1 ? backward : forward)++;
      ++j;
    }
    ++s.edges;
    const int uses = forward + backward;
    if (uses == 1) {
      ++s.boundary_edges;
    } else if (uses > 2 || forward != 1 || backward != 1) {
      ++s.non_manifold_edges;  // more than two faces, or two faces with clashing winding
    }
    i = j;
  }
  return s;
}

}  // namespace spatia
