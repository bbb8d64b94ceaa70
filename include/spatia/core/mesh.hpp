// spatia/core/mesh.hpp — an indexed triangle mesh with per-vertex normals, and the
// measurements every mesh producer is checked with (area, volume, edge manifoldness).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace spatia {

/// An allocator whose resize() leaves new elements default-initialised (uninitialised for
/// plain data): mesh producers fill every element they size, so zeroing them first would
/// only cost a pass over the memory.
namespace detail {
/// Large blocks (>= kBigBlock bytes) straight from the kernel, 2 MiB aligned and marked for
/// transparent huge pages before anything touches them (Linux; elsewhere operator new).
/// Through the C heap they would often reuse memory already mapped in 4 KiB pages, and a
/// mesh or volume written in scattered order over tens of MB then misses the TLB throughout.
inline constexpr std::size_t kBigBlock = std::size_t{4} << 20;
void* big_alloc(std::size_t bytes);
void big_free(void* p, std::size_t bytes) noexcept;
}  // namespace detail

template <class T>
struct DefaultInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  DefaultInitAllocator() = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}  // NOLINT
  T* allocate(std::size_t n) {
    if (n > std::size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
    if (n * sizeof(T) >= detail::kBigBlock) return static_cast<T*>(detail::big_alloc(n * sizeof(T)));
    return std::allocator<T>::allocate(n);
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) >= detail::kBigBlock) {
      detail::big_free(p, n * sizeof(T));
      return;
    }
    std::allocator<T>::deallocate(p, n);
  }
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

template <class T>
using PodVector = std::vector<T, DefaultInitAllocator<T>>;

struct Mesh {
  PodVector<std::array<float, 3>> positions;
  PodVector<std::array<float, 3>> normals;  // unit length, one per position (may be empty)
  PodVector<std::array<std::uint32_t, 3>> triangles;  // counter-clockwise seen from outside
  std::size_t heap_bytes() const {
    return positions.capacity() * sizeof(positions[0]) + normals.capacity() * sizeof(normals[0]) +
           triangles.capacity() * sizeof(triangles[0]);
  }
};

struct MeshStats {
  std::size_t vertices = 0;
  std::size_t triangles = 0;
  double area = 0.0;            // sum of triangle areas
  double volume = 0.0;          // signed enclosed volume (divergence theorem); > 0 when outward
  std::size_t edges = 0;        // distinct undirected edges
  std::size_t boundary_edges = 0;     // used by one triangle
  std::size_t non_manifold_edges = 0; // used by more than two, or twice in the same direction
  std::size_t degenerate_triangles = 0;  // repeated index or zero area
  long long euler() const {
    return static_cast<long long>(vertices) - static_cast<long long>(edges) +
           static_cast<long long>(triangles);
  }
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0; }
};

/// Measures a mesh (O(T log T)). Vertices that no triangle uses are not counted in vertices.
MeshStats mesh_stats(const Mesh& m);

}  // namespace spatia
