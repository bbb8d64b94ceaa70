// iso: analytic volumes against exact area, volume and topology; the case table on every
// configuration and on noise; the real ch2 volume; NIfTI files of every flavour written here
// byte by byte; bad files; mesh file round trips.
#include <gtest/gtest.h>
#include <nifti1.h>
#include <nifti2.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "spatia/core/mesh.hpp"
#include "spatia/iso/marching_cubes.hpp"
#include "spatia/iso/mesh_io.hpp"
#include "spatia/iso/volume.hpp"
#include "spatia_scenes/particles.hpp"

namespace spatia::iso {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = std::numbers::pi;

std::string tmp(const std::string& name) {
  fs::create_directories(SPATIA_TEST_TMP);
  return std::string(SPATIA_TEST_TMP) + "/" + std::to_string(::getpid()) + "." + name;
}

template <class F>
Volume make_volume(int nx, int ny, int nz, F f) {
  Volume v;
  v.nx = nx;
  v.ny = ny;
  v.nz = nz;
  v.data.resize(v.voxels());
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        v.data[(static_cast<std::size_t>(k) * ny + j) * nx + i] = static_cast<float>(f(i, j, k));
  v.update_range();
  return v;
}

Mesh extract(const Volume& v, float level, bool interp = true, int threads = 2, bool voxel = true) {
  ThreadPool pool(threads);
  ExtractOptions o;
  o.level = level;
  o.interpolate = interp;
  o.voxel_coords = voxel;
  auto m = extract_isosurface(v, o, pool);
  EXPECT_TRUE(m.ok()) << (m.ok() ? "" : m.error().message);
  return m.ok() ? std::move(*m) : Mesh{};
}

// Signed distance, positive inside: level 0 is the surface.
Volume sphere(double r, int n) {
  const double c = (n - 1) / 2.0;
  return make_volume(n, n, n, [&](int i, int j, int k) {
    return r - std::sqrt((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c));
  });
}

Volume torus(double big, double small, int n, int nz) {
  const double c = (n - 1) / 2.0, cz = (nz - 1) / 2.0;
  return make_volume(n, n, nz, [&](int i, int j, int k) {
    const double q = std::sqrt((i - c) * (i - c) + (j - c) * (j - c)) - big;
    return small - std::sqrt(q * q + (k - cz) * (k - cz));
  });
}

TEST(Iso, case_table_triangulates_every_configuration_without_fallback) {
  EXPECT_EQ(detail::case_table_fallbacks(), 0);
  EXPECT_EQ(detail::case_triangle_count(0), 0u);
  EXPECT_EQ(detail::case_triangle_count(255), 0u);
  EXPECT_EQ(detail::case_triangle_count(1), 1u);    // one corner: one triangle
  EXPECT_EQ(detail::case_triangle_count(0x0f), 2u);  // a face of four: a quad
  // Every single-cube configuration, padded by outside voxels: a closed surface.
  for (int config = 1; config < 255; ++config) {
    Volume v = make_volume(4, 4, 4, [&](int i, int j, int k) {
      if (i < 1 || i > 2 || j < 1 || j > 2 || k < 1 || k > 2) return 0;
      const int corner = (i - 1) | ((j - 1) << 1) | ((k - 1) << 2);
      return (config >> corner) & 1;
    });
    const MeshStats s = mesh_stats(extract(v, 1.0f));
    ASSERT_TRUE(s.closed()) << "config " << config << ": boundary " << s.boundary_edges
                            << " non-manifold " << s.non_manifold_edges;
    EXPECT_EQ(s.degenerate_triangles, 0u) << config;
    EXPECT_GT(s.volume, 0.0) << "config " << config << " is wound inwards";
  }
}

TEST(Iso, sphere_area_volume_and_topology) {
  const double r = 30.0;
  const Mesh m = extract(sphere(r, 72), 0.0f);
  const MeshStats s = mesh_stats(m);
  EXPECT_NEAR(s.area, 4 * kPi * r * r, 0.005 * 4 * kPi * r * r);
  EXPECT_NEAR(s.volume, 4.0 / 3.0 * kPi * r * r * r, 0.005 * 4.0 / 3.0 * kPi * r * r * r);
  EXPECT_TRUE(s.closed());
  EXPECT_EQ(s.euler(), 2);
  EXPECT_EQ(s.degenerate_triangles, 0u);
  // Normals from the gradient point outwards, away from the centre.
  const double c = 35.5;
  for (std::size_t i = 0; i < m.positions.size(); ++i) {
    const auto& p = m.positions[i];
    const auto& n = m.normals[i];
    ASSERT_GT((p[0] - c) * n[0] + (p[1] - c) * n[1] + (p[2] - c) * n[2], 0.0) << i;
  }
}

TEST(Iso, torus_area_volume_and_topology) {
  const double big = 24.0, small = 10.0;
  const MeshStats s = mesh_stats(extract(torus(big, small, 76, 28), 0.0f));
  EXPECT_NEAR(s.area, 4 * kPi * kPi * big * small, 0.005 * 4 * kPi * kPi * big * small);
  EXPECT_NEAR(s.volume, 2 * kPi * kPi * big * small * small, 0.005 * 2 * kPi * kPi * big * small * small);
  EXPECT_TRUE(s.closed());
  EXPECT_EQ(s.euler(), 0);
}

TEST(Iso, interpolation_off_puts_vertices_at_edge_midpoints) {
  const Mesh m = extract(sphere(10.0, 26), 0.0f, false);
  ASSERT_FALSE(m.positions.empty());
  for (const auto& p : m.positions) {
    int halves = 0, whole = 0;
    for (float x : p) {
      const double f = x - std::floor(x);
      halves += f == 0.5;
      whole += f == 0.0;
    }
    ASSERT_EQ(halves, 1);
    ASSERT_EQ(whole, 2);
  }
  EXPECT_TRUE(mesh_stats(m).closed());
}

TEST(Iso, same_mesh_for_any_number_of_threads) {
  const Volume v = torus(12.0, 5.0, 40, 16);
  const Mesh a = extract(v, 0.0f, true, 1);
  for (int t : {2, 3, 8}) {
    const Mesh b = extract(v, 0.0f, true, t);
    EXPECT_EQ(a.positions, b.positions) << t;
    EXPECT_EQ(a.triangles, b.triangles) << t;
  }
}

// Integer noise with levels equal to voxel values: the degenerate case of marching cubes.
TEST(Iso, noise_at_levels_equal_to_voxel_values_is_closed_and_manifold) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    scenes::Rng rng(seed);
    const Volume v = make_volume(20, 17, 15, [&](int i, int j, int k) {
      if (i == 0 || j == 0 || k == 0 || i == 19 || j == 16 || k == 14) return 0.0;  // zero border
      return std::floor(rng.uniform() * 4.0);
    });
    for (float level : {1.0f, 2.0f, 3.0f}) {
      for (bool interp : {true, false}) {
        const MeshStats s = mesh_stats(extract(v, level, interp, 3));
        EXPECT_TRUE(s.closed()) << seed << " " << level << " boundary " << s.boundary_edges << " nm "
                                << s.non_manifold_edges;
        EXPECT_EQ(s.degenerate_triangles, 0u) << seed << " " << level;
        EXPECT_GT(s.volume, 0.0);
      }
    }
  }
}

// The bit-plane fast path against the scalar reference: identical meshes on random volumes
// of awkward sizes (rows of 1, 63, 64, 65 and 130 voxels), with and without interpolation.
TEST(Iso, fast_path_reproduces_the_reference_exactly) {
  int seed = 0;
  for (int nx : {1, 2, 63, 64, 65, 130}) {
    for (int ny : {1, 5}) {
      scenes::Rng rng(static_cast<std::uint64_t>(++seed));
      const Volume v = make_volume(nx, ny + 1, 4, [&](int, int, int) { return rng.uniform() < 0.4 ? rng.uniform() * 3 : 0.0; });
      if (!(v.max_value > v.min_value)) continue;
      for (bool interp : {true, false}) {
        ThreadPool pool(3);
        ExtractOptions o;
        o.level = 0.7f * v.max_value;
        o.interpolate = interp;
        o.voxel_coords = true;
        auto fast = extract_isosurface(v, o, pool);
        auto ref = detail::extract_isosurface_reference(v, o, pool);
        ASSERT_TRUE(fast.ok() && ref.ok());
        EXPECT_EQ(fast->positions, ref->positions) << nx << "x" << ny;
        EXPECT_EQ(fast->normals, ref->normals) << nx << "x" << ny;
        EXPECT_EQ(fast->triangles, ref->triangles) << nx << "x" << ny;
      }
    }
  }
}

// A ball cut by the volume's faces: open without close_borders, closed with it; the cap
// lies less than a voxel outside the volume, and everything else is the same surface.
TEST(Iso, close_borders_caps_a_surface_cut_by_the_volume) {
  const Volume v = make_volume(20, 17, 15, [](int i, int j, int k) {
    return 12.0 - std::sqrt((i - 4.0) * (i - 4.0) + (j - 8.0) * (j - 8.0) + (k - 7.0) * (k - 7.0));
  });
  for (bool voxel : {true, false}) {
    Volume w = v;
    if (!voxel) w.affine = {-2, 0, 0, 10, 0, 1.5, 0, -3, 0, 0, 1, 7, 0, 0, 0, 1};
    ThreadPool pool(3);
    ExtractOptions o;
    o.level = 0.0f;
    o.voxel_coords = voxel;
    auto open = extract_isosurface(w, o, pool);
    o.close_borders = true;
    auto closed = extract_isosurface(w, o, pool);
    auto closed_ref = detail::extract_isosurface_reference(w, o, pool);
    ASSERT_TRUE(open.ok() && closed.ok() && closed_ref.ok());
    const MeshStats so = mesh_stats(*open), sc = mesh_stats(*closed);
    EXPECT_GT(so.boundary_edges, 0u);
    EXPECT_TRUE(sc.closed()) << "boundary " << sc.boundary_edges << " non-manifold " << sc.non_manifold_edges;
    EXPECT_EQ(sc.euler(), 2);
    EXPECT_EQ(sc.degenerate_triangles, 0u);
    EXPECT_GT(sc.volume, 0.0);  // wound outwards, mirrored affine too
    EXPECT_EQ(closed->positions, closed_ref->positions);
    EXPECT_EQ(closed->triangles, closed_ref->triangles);
    // Every vertex of the open surface is one of the closed one's, at the same coordinates.
    std::set<std::array<float, 3>> all(closed->positions.begin(), closed->positions.end());
    for (const auto& p : open->positions) ASSERT_TRUE(all.count(p)) << p[0] << " " << p[1] << " " << p[2];
    if (voxel) {
      // The cap: between the border voxels and the minimum one step outside them.
      float lo = 0.0f;
      for (const auto& p : closed->positions) {
        lo = std::min({lo, p[0], p[1], p[2]});
        EXPECT_GT(p[0], -1.0f);
        EXPECT_LT(p[0], 20.0f);
        EXPECT_GT(p[1], -1.0f);
        EXPECT_LT(p[1], 17.0f);
        EXPECT_GT(p[2], -1.0f);
        EXPECT_LT(p[2], 15.0f);
      }
      EXPECT_LT(lo, 0.0f);  // the ball reaches past i = 0: capped outside it
    }
  }
}

TEST(Iso, nan_voxels_are_outside) {
  Volume v = sphere(8.0, 20);
  v.data[(10u * 20u + 10u) * 20u + 10u] = std::nanf("");  // voxel (10,10,10), inside the ball
  v.update_range();
  EXPECT_EQ(v.nan_count, 1u);
  const MeshStats s = mesh_stats(extract(v, 0.0f));
  EXPECT_TRUE(s.closed());
  EXPECT_EQ(s.euler(), 4);  // the ball and the small cavity around the NaN voxel
}

TEST(Iso, level_outside_the_range_is_a_clear_error) {
  const Volume v = sphere(5.0, 14);
  ThreadPool pool(1);
  ExtractOptions o;
  o.level = 100.0f;
  auto m = extract_isosurface(v, o, pool);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("outside the volume's range"), std::string::npos);
  o.level = v.min_value;
  EXPECT_FALSE(extract_isosurface(v, o, pool).ok());
}

TEST(Iso, mirrored_affine_keeps_the_winding_outward) {
  Volume v = sphere(6.0, 16);
  v.affine = {-2, 0, 0, 10, 0, 1.5, 0, -3, 0, 0, 1, 7, 0, 0, 0, 1};  // x mirrored, anisotropic
  const MeshStats s = mesh_stats(extract(v, 0.0f, true, 2, false));
  EXPECT_TRUE(s.closed());
  EXPECT_NEAR(s.volume, 4.0 / 3.0 * kPi * 216 * 3.0, 0.03 * 4.0 / 3.0 * kPi * 216 * 3.0);  // det = 3
}

// ---- NIfTI files written here ----
template <class T>
std::vector<unsigned char> bytes_of(const std::vector<T>& v, bool swap) {
  std::vector<unsigned char> b(v.size() * sizeof(T));
  std::memcpy(b.data(), v.data(), b.size());
  if (swap && sizeof(T) > 1)
    for (std::size_t i = 0; i < b.size(); i += sizeof(T)) std::reverse(b.begin() + i, b.begin() + i + sizeof(T));
  return b;
}

nifti_1_header header1(int nx, int ny, int nz, int nt, short datatype, short bitpix) {
  nifti_1_header h{};
  h.sizeof_hdr = 348;
  h.dim[0] = nt > 1 ? 4 : 3;
  h.dim[1] = static_cast<short>(nx);
  h.dim[2] = static_cast<short>(ny);
  h.dim[3] = static_cast<short>(nz);
  h.dim[4] = static_cast<short>(nt);
  for (int i = 5; i < 8; ++i) h.dim[i] = 1;
  h.datatype = datatype;
  h.bitpix = bitpix;
  for (int i = 0; i < 8; ++i) h.pixdim[i] = 1.0f;
  h.pixdim[1] = 0.5f;
  h.pixdim[2] = 2.0f;
  h.vox_offset = 352.0f;
  h.scl_slope = 0.0f;
  std::memcpy(h.magic, "n+1\0", 4);
  return h;
}

void swap2(void* p) { auto* b = static_cast<unsigned char*>(p); std::swap(b[0], b[1]); }
void swap4(void* p) { auto* b = static_cast<unsigned char*>(p); std::swap(b[0], b[3]); std::swap(b[1], b[2]); }

// Byte-swaps the fields a reader needs (a big-endian file written on this machine).
void to_big_endian(nifti_1_header& h) {
  swap4(&h.sizeof_hdr);
  for (auto& d : h.dim) swap2(&d);
  swap2(&h.datatype);
  swap2(&h.bitpix);
  for (auto& p : h.pixdim) swap4(&p);
  swap4(&h.vox_offset);
  swap4(&h.scl_slope);
  swap4(&h.scl_inter);
  swap2(&h.qform_code);
  swap2(&h.sform_code);
  for (auto* f : {&h.quatern_b, &h.quatern_c, &h.quatern_d, &h.qoffset_x, &h.qoffset_y, &h.qoffset_z}) swap4(f);
  for (auto* row : {h.srow_x, h.srow_y, h.srow_z})
    for (int i = 0; i < 4; ++i) swap4(&row[i]);
}

void write_nii(const std::string& path, const nifti_1_header& h, const std::vector<unsigned char>& data, bool gz) {
  std::string bytes(reinterpret_cast<const char*>(&h), sizeof h);
  bytes.append(4, '\0');  // extension flag
  bytes.append(reinterpret_cast<const char*>(data.data()), data.size());
  if (gz) {
    gzFile f = gzopen(path.c_str(), "wb");
    gzwrite(f, bytes.data(), static_cast<unsigned>(bytes.size()));
    gzclose(f);
  } else {
    std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
}

TEST(Nifti, reads_every_integer_and_float_datatype_both_byte_orders_and_gzip) {
  const int nx = 5, ny = 4, nz = 3;
  std::vector<double> ref(static_cast<std::size_t>(nx * ny * nz));
  for (std::size_t i = 0; i < ref.size(); ++i) ref[i] = static_cast<double>(i % 100);
  auto check = [&](const std::string& path, const char* what) {
    auto v = load_nifti(path);
    ASSERT_TRUE(v.ok()) << what << ": " << v.error().message;
    ASSERT_EQ(v->nx, nx);
    ASSERT_EQ(v->ny, ny);
    ASSERT_EQ(v->nz, nz);
    EXPECT_DOUBLE_EQ(v->spacing[0], 0.5) << what;
    EXPECT_DOUBLE_EQ(v->spacing[1], 2.0) << what;
    for (std::size_t i = 0; i < ref.size(); ++i) ASSERT_EQ(v->data[i], static_cast<float>(ref[i])) << what << " " << i;
  };
  auto run = [&]<class T>(T, short dt, const char* name) {
    std::vector<T> vals(ref.begin(), ref.end());
    for (bool big : {false, true}) {
      for (bool gz : {false, true}) {
        nifti_1_header h = header1(nx, ny, nz, 1, dt, static_cast<short>(8 * sizeof(T)));
        if (big) to_big_endian(h);
        const std::string path = tmp(std::string(name) + (big ? ".be" : ".le") + (gz ? ".nii.gz" : ".nii"));
        write_nii(path, h, bytes_of(vals, big), gz);
        check(path, path.c_str());
      }
    }
  };
  run(std::uint8_t{}, DT_UINT8, "u8");
  run(std::int8_t{}, DT_INT8, "i8");
  run(std::int16_t{}, DT_INT16, "i16");
  run(std::uint16_t{}, DT_UINT16, "u16");
  run(std::int32_t{}, DT_INT32, "i32");
  run(std::uint32_t{}, DT_UINT32, "u32");
  run(std::int64_t{}, DT_INT64, "i64");
  run(std::uint64_t{}, DT_UINT64, "u64");
  run(float{}, DT_FLOAT32, "f32");
  run(double{}, DT_FLOAT64, "f64");
}

TEST(Nifti, applies_scaling_picks_a_volume_and_prefers_sform) {
  const int n = 4;
  std::vector<std::int16_t> vals(static_cast<std::size_t>(n * n * n * 3));
  for (std::size_t i = 0; i < vals.size(); ++i) vals[i] = static_cast<std::int16_t>(i / (n * n * n));  // volume index
  nifti_1_header h = header1(n, n, n, 3, DT_INT16, 16);
  h.scl_slope = 2.0f;
  h.scl_inter = 10.0f;
  h.qform_code = 1;
  h.quatern_b = h.quatern_c = h.quatern_d = 0.0f;
  h.qoffset_x = 100.0f;
  h.pixdim[0] = 1.0f;
  h.sform_code = 2;
  const float srow[3][4] = {{0, 1, 0, -5}, {1, 0, 0, 6}, {0, 0, 3, 7}};
  std::memcpy(h.srow_x, srow[0], sizeof srow[0]);
  std::memcpy(h.srow_y, srow[1], sizeof srow[1]);
  std::memcpy(h.srow_z, srow[2], sizeof srow[2]);
  const std::string path = tmp("4d.nii");
  write_nii(path, h, bytes_of(vals, false), false);
  LoadOptions lo;
  lo.volume = 2;
  auto v = load_nifti(path, lo);
  ASSERT_TRUE(v.ok()) << v.error().message;
  EXPECT_EQ(v->volumes, 3);
  EXPECT_EQ(v->data[0], 2 * 2.0f + 10.0f);
  EXPECT_EQ(v->affine_source, "sform");
  EXPECT_EQ(v->affine[1], 1.0);
  EXPECT_EQ(v->affine[3], -5.0);
  EXPECT_EQ(v->affine[10], 3.0);
  lo.volume = 3;
  auto bad = load_nifti(path, lo);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("volume 3 does not exist"), std::string::npos);
  // Without the sform, the qform (identity rotation, offset 100 in x).
  h.sform_code = 0;
  write_nii(path, h, bytes_of(vals, false), false);
  auto q = load_nifti(path);
  ASSERT_TRUE(q.ok());
  EXPECT_EQ(q->affine_source, "qform");
  EXPECT_DOUBLE_EQ(q->affine[3], 100.0);
  EXPECT_DOUBLE_EQ(q->affine[0], 0.5);
}

TEST(Nifti, picks_a_volume_of_a_5d_file) {
  // dims 2x2x2, 3 time points, 2 components: 6 volumes, volume v filled with v.
  std::vector<float> vals(8 * 6);
  for (std::size_t i = 0; i < vals.size(); ++i) vals[i] = static_cast<float>(i / 8);
  nifti_1_header h = header1(2, 2, 2, 3, DT_FLOAT32, 32);
  h.dim[0] = 5;
  h.dim[5] = 2;
  const std::string path = tmp("5d.nii");
  write_nii(path, h, bytes_of(vals, false), false);
  for (int k : {0, 4, 5}) {
    LoadOptions lo;
    lo.volume = k;
    auto v = load_nifti(path, lo);
    ASSERT_TRUE(v.ok()) << v.error().message;
    EXPECT_EQ(v->volumes, 6);
    EXPECT_EQ(v->data[7], static_cast<float>(k));
  }
  LoadOptions lo;
  lo.volume = 6;
  EXPECT_FALSE(load_nifti(path, lo).ok());
}

TEST(Nifti, reads_hdr_img_pairs_and_nifti2) {
  const int n = 3;
  std::vector<float> vals(27);
  for (std::size_t i = 0; i < vals.size(); ++i) vals[i] = static_cast<float>(i) * 0.25f;
  nifti_1_header h = header1(n, n, n, 1, DT_FLOAT32, 32);
  std::memcpy(h.magic, "ni1\0", 4);
  h.vox_offset = 0.0f;
  const std::string hdr = tmp("pair.hdr"), img = tmp("pair.img");
  std::ofstream(hdr, std::ios::binary).write(reinterpret_cast<const char*>(&h), sizeof h);
  std::ofstream(img, std::ios::binary).write(reinterpret_cast<const char*>(vals.data()), 27 * 4);
  auto v = load_nifti(hdr);
  ASSERT_TRUE(v.ok()) << v.error().message;
  EXPECT_EQ(v->data[26], 6.5f);

  nifti_2_header h2{};
  h2.sizeof_hdr = 540;
  std::memcpy(h2.magic, "n+2\0\r\n\032\n", 8);
  h2.datatype = DT_FLOAT32;
  h2.bitpix = 32;
  h2.dim[0] = 3;
  for (int i = 1; i < 8; ++i) h2.dim[i] = i <= 3 ? n : 1;
  for (double& p : h2.pixdim) p = 1.0;
  h2.vox_offset = 544;
  const std::string p2 = tmp("v2.nii");
  std::string bytes(reinterpret_cast<const char*>(&h2), sizeof h2);
  bytes.append(4, '\0');
  bytes.append(reinterpret_cast<const char*>(vals.data()), 27 * 4);
  std::ofstream(p2, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  auto v2 = load_nifti(p2);
  ASSERT_TRUE(v2.ok()) << v2.error().message;
  EXPECT_EQ(v2->nifti_version, 2);
  EXPECT_EQ(v2->data[13], 3.25f);
}

TEST(Nifti, bad_files_are_clear_errors_before_any_allocation) {
  auto expect_error = [](const std::string& path, const char* part) {
    auto v = load_nifti(path);
    ASSERT_FALSE(v.ok()) << path;
    EXPECT_NE(v.error().message.find(path), std::string::npos) << v.error().message;
    EXPECT_NE(v.error().message.find(part), std::string::npos) << v.error().message;
  };
  expect_error(tmp("missing.nii"), "no such file");
  const std::string junk = tmp("junk.nii");
  std::ofstream(junk, std::ios::binary) << std::string(400, 'x');
  expect_error(junk, "not a readable NIfTI");
  std::vector<std::uint8_t> vals(64, 7);
  nifti_1_header h = header1(4, 4, 4, 1, DT_UINT8, 8);
  const std::string trunc = tmp("trunc.nii");
  write_nii(trunc, h, std::vector<unsigned char>(vals.begin(), vals.begin() + 30), false);
  expect_error(trunc, "truncated");
  const std::string trunc_gz = tmp("trunc.nii.gz");
  write_nii(trunc_gz, h, std::vector<unsigned char>(vals.begin(), vals.begin() + 30), true);
  expect_error(trunc_gz, "");
  // A gzip stream cut in the middle.
  const std::string cut = tmp("cut.nii.gz");
  write_nii(cut, h, std::vector<unsigned char>(vals.begin(), vals.end()), true);
  {
    std::ifstream in(cut, std::ios::binary);
    std::string b((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(cut, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size() / 2));
  }
  expect_error(cut, "");
  nifti_1_header huge = header1(32000, 32000, 32000, 1, DT_FLOAT32, 32);
  const std::string big = tmp("huge.nii");
  write_nii(big, huge, {}, false);
  expect_error(big, "GiB");
  nifti_1_header zero = header1(4, 0, 4, 1, DT_UINT8, 8);
  const std::string z = tmp("zero.nii");
  write_nii(z, zero, vals, false);
  auto zv = load_nifti(z);
  ASSERT_FALSE(zv.ok());
  nifti_1_header cplx = header1(2, 2, 2, 1, DT_COMPLEX64, 64);
  const std::string c = tmp("complex.nii");
  write_nii(c, cplx, std::vector<unsigned char>(64, 0), false);
  expect_error(c, "COMPLEX64");
  nifti_1_header rgb = header1(2, 2, 2, 1, DT_RGB24, 24);
  const std::string rp = tmp("rgb.nii");
  write_nii(rp, rgb, std::vector<unsigned char>(24, 0), false);
  expect_error(rp, "RGB24");
}

TEST(Nifti, the_real_ch2_volume) {
  const std::string path = "/usr/share/mricron/templates/ch2.nii.gz";
  if (!fs::exists(path)) GTEST_SKIP() << "mricron-data is not installed";
  auto v = load_nifti(path);
  ASSERT_TRUE(v.ok()) << v.error().message;
  EXPECT_EQ(v->nx, 181);
  EXPECT_EQ(v->ny, 217);
  EXPECT_EQ(v->nz, 181);
  EXPECT_EQ(v->affine_source, "sform");
  auto level = level_from_normalized(*v, 100.0);
  ASSERT_TRUE(level.ok());
  ThreadPool pool(2);
  ExtractOptions o;
  o.level = *level;
  auto m = extract_isosurface(*v, o, pool);
  ASSERT_TRUE(m.ok()) << m.error().message;
  const MeshStats s = mesh_stats(*m);
  EXPECT_GT(s.triangles, 100000u);
  EXPECT_EQ(s.degenerate_triangles, 0u);
  EXPECT_EQ(s.non_manifold_edges, 0u);
  // In millimetres: the head is about 15-20 cm across.
  float lo = 1e9f, hi = -1e9f;
  for (const auto& p : m->positions) lo = std::min(lo, p[0]), hi = std::max(hi, p[0]);
  EXPECT_GT(hi - lo, 100.0f);
  EXPECT_LT(hi - lo, 200.0f);
}

// ---- mesh files ----
TEST(MeshIo, round_trips_through_every_format) {
  const Mesh m = extract(torus(8.0, 3.0, 24, 10), 0.0f);
  const MeshStats ref = mesh_stats(m);
  for (MeshFormat f : {MeshFormat::stl, MeshFormat::stl_ascii, MeshFormat::ply, MeshFormat::obj}) {
    const std::string path = tmp(std::string("rt.") + (f == MeshFormat::ply ? "ply" : f == MeshFormat::obj ? "obj" : "stl"));
    ASSERT_TRUE(write_mesh(m, path, f).ok()) << mesh_format_name(f);
    EXPECT_FALSE(fs::exists(path + ".tmp"));
    auto back = read_mesh(path);
    ASSERT_TRUE(back.ok()) << mesh_format_name(f) << ": " << back.error().message;
    const MeshStats s = mesh_stats(*back);
    EXPECT_EQ(s.triangles, ref.triangles) << mesh_format_name(f);
    EXPECT_EQ(s.vertices, ref.vertices) << mesh_format_name(f);
    EXPECT_TRUE(s.closed()) << mesh_format_name(f);
    EXPECT_NEAR(s.area, ref.area, 1e-4 * ref.area) << mesh_format_name(f);
    EXPECT_NEAR(s.volume, ref.volume, 1e-4 * ref.volume) << mesh_format_name(f);
  }
}

TEST(MeshIo, a_failed_write_leaves_the_old_file) {
  const std::string path = tmp("keep.stl");
  std::ofstream(path) << "old";
  EXPECT_FALSE(write_mesh(Mesh{{}, {}, {{0, 1, 2}}}, path, MeshFormat::stl).ok());  // bad indices
  std::ifstream in(path);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "old");
  EXPECT_FALSE(write_mesh(Mesh{}, "/nonexistent-dir/x.stl", MeshFormat::stl).ok());
}

TEST(MeshIo, bad_mesh_files_are_errors) {
  EXPECT_FALSE(read_mesh_bytes("hello", MeshFormat::stl, "x").ok());
  EXPECT_FALSE(read_mesh_bytes("solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 nan\n", MeshFormat::stl, "x").ok());
  std::string bin(84, '\0');
  const std::uint32_t n = 1000000;  // claims far more triangles than the bytes hold
  std::memcpy(&bin[80], &n, 4);
  EXPECT_FALSE(read_mesh_bytes(bin, MeshFormat::stl, "x").ok());
  EXPECT_FALSE(read_mesh_bytes("v 0 0 0\nf 1 2 3\n", MeshFormat::obj, "x").ok());
  EXPECT_FALSE(read_mesh_bytes("ply\nformat binary_little_endian 1.0\nelement vertex 99999999\nproperty float x\n"
                               "property float y\nproperty float z\nend_header\n",
                               MeshFormat::ply, "x")
                   .ok());
}

}  // namespace
}  // namespace spatia::iso
