// nifti.cpp — NIfTI volumes through nifticlib. nifticlib parses the header (NIfTI-1/-2,
// ANALYZE, .hdr/.img pairs, byte order, qform/sform); the voxel data is then read here in
// chunks through zlib (plain or gzip files alike), converted to float and scaled, so that a
// header can be checked against memory and against the file before anything is allocated,
// and loading can report progress.
#include <fmt/format.h>
#include <nifti2_io.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <type_traits>

#include "spatia/iso/volume.hpp"

namespace spatia::iso {

namespace {

// Minimum, maximum and count of non-finite values, branch-free so that it vectorises.
struct RangeAccumulator {
  static constexpr float kInf = std::numeric_limits<float>::infinity();
  float lo = kInf, hi = -kInf;
  std::size_t n = 0, bad = 0;
  void add(const float* p, std::size_t count) {
    // Eight independent lanes (the loop vectorises); finiteness from the exponent bits.
    float l[8], h[8];
    std::uint32_t b[8] = {};
    for (int k = 0; k < 8; ++k) l[k] = lo, h[k] = hi;
    std::size_t i = 0;
    for (; i + 8 <= count; i += 8) {
      for (int k = 0; k < 8; ++k) {
        const float v = p[i + static_cast<std::size_t>(k)];
        std::uint32_t bits;
        std::memcpy(&bits, &v, 4);
        const bool finite = (bits & 0x7f800000u) != 0x7f800000u;
        const float a = finite ? v : kInf;
        const float c = finite ? v : -kInf;
        l[k] = a < l[k] ? a : l[k];
        h[k] = c > h[k] ? c : h[k];
        b[k] += finite ? 0u : 1u;
      }
    }
    for (; i < count; ++i) {
      const float v = p[i];
      if (std::isfinite(v)) {
        l[0] = std::min(l[0], v);
        h[0] = std::max(h[0], v);
      } else {
        ++b[0];
      }
    }
    for (int k = 0; k < 8; ++k) {
      lo = std::min(lo, l[k]);
      hi = std::max(hi, h[k]);
      bad += b[k];
    }
    n += count;
  }
  void store(Volume& v) const {
    v.nan_count = bad;
    v.min_value = bad == n ? 0.0f : lo;
    v.max_value = bad == n ? 0.0f : hi;
  }
};

}  // namespace

void Volume::update_range() {
  RangeAccumulator r;
  for (std::size_t i = 0; i < data.size(); i += std::size_t{1} << 30)
    r.add(data.data() + i, std::min(data.size() - i, std::size_t{1} << 30));
  r.store(*this);
}

namespace {

struct NimDeleter {
  void operator()(nifti_image* p) const { nifti_image_free(p); }
};

struct GzDeleter {
  void operator()(gzFile_s* f) const { gzclose(f); }
};

// Bytes per voxel and the name of a datatype we can convert, or 0 when unsupported.
int supported_bytes(int dt, std::string& name) {
  switch (dt) {
    case DT_UINT8: name = "UINT8"; return 1;
    case DT_INT8: name = "INT8"; return 1;
    case DT_INT16: name = "INT16"; return 2;
    case DT_UINT16: name = "UINT16"; return 2;
    case DT_INT32: name = "INT32"; return 4;
    case DT_UINT32: name = "UINT32"; return 4;
    case DT_INT64: name = "INT64"; return 8;
    case DT_UINT64: name = "UINT64"; return 8;
    case DT_FLOAT32: name = "FLOAT32"; return 4;
    case DT_FLOAT64: name = "FLOAT64"; return 8;
    default: return 0;
  }
}

std::string unsupported_name(int dt) {
  switch (dt) {
    case DT_COMPLEX64: return "COMPLEX64";
    case DT_COMPLEX128: return "COMPLEX128";
    case DT_COMPLEX256: return "COMPLEX256";
    case DT_RGB24: return "RGB24";
    case DT_RGBA32: return "RGBA32";
    case DT_FLOAT128: return "FLOAT128";
    case DT_BINARY: return "BINARY (1 bit)";
    default: return fmt::format("code {}", dt);
  }
}

// Converts n voxels of type T to float. For integer types it also widens [lo, hi] to their
// range, measured on the integers in the same loop (a reduction that vectorises, unlike one
// over floats that must mind NaN); integers are always finite.
template <class T>
void convert(const unsigned char* src, std::size_t n, bool swap, float* dst, double& lo,
             double& hi) {
  T mn = std::numeric_limits<T>::max(), mx = std::numeric_limits<T>::lowest();
  auto put = [&](std::size_t i, T v) {
    dst[i] = static_cast<float>(v);
    if constexpr (std::is_integral_v<T>) {
      mn = v < mn ? v : mn;
      mx = v > mx ? v : mx;
    }
  };
  if (swap && sizeof(T) > 1) {
    for (std::size_t i = 0; i < n; ++i) {
      unsigned char b[sizeof(T)];
      std::memcpy(b, src + i * sizeof(T), sizeof(T));
      std::reverse(b, b + sizeof(T));
      T v;
      std::memcpy(&v, b, sizeof(T));
      put(i, v);
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      T v;
      std::memcpy(&v, src + i * sizeof(T), sizeof(T));
      put(i, v);
    }
  }
  if constexpr (std::is_integral_v<T>) {
    if (n == 0) return;
    // float conversion is monotone: the converted range is that of the integers.
    lo = std::min(lo, static_cast<double>(static_cast<float>(mn)));
    hi = std::max(hi, static_cast<double>(static_cast<float>(mx)));
  } else {
    (void)lo, (void)hi;
  }
}

bool integer_datatype(int dt) { return dt != DT_FLOAT32 && dt != DT_FLOAT64; }

// lo/hi: the range so far, kept for integer datatypes only.
void convert_any(int dt, const unsigned char* src, std::size_t n, bool swap, float* dst,
                 double& lo, double& hi) {
  switch (dt) {
    case DT_UINT8: convert<std::uint8_t>(src, n, swap, dst, lo, hi); break;
    case DT_INT8: convert<std::int8_t>(src, n, swap, dst, lo, hi); break;
    case DT_INT16: convert<std::int16_t>(src, n, swap, dst, lo, hi); break;
    case DT_UINT16: convert<std::uint16_t>(src, n, swap, dst, lo, hi); break;
    case DT_INT32: convert<std::int32_t>(src, n, swap, dst, lo, hi); break;
    case DT_UINT32: convert<std::uint32_t>(src, n, swap, dst, lo, hi); break;
    case DT_INT64: convert<std::int64_t>(src, n, swap, dst, lo, hi); break;
    case DT_UINT64: convert<std::uint64_t>(src, n, swap, dst, lo, hi); break;
    case DT_FLOAT32: convert<float>(src, n, swap, dst, lo, hi); break;
    case DT_FLOAT64: convert<double>(src, n, swap, dst, lo, hi); break;
    default: break;
  }
}

// The uncompressed size a gzip file claims in its trailer (mod 2^32), if it is one.
bool gzip_isize(const std::string& path, std::uint64_t& isize) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  unsigned char magic[2] = {0, 0};
  bool ok = std::fread(magic, 1, 2, f) == 2 && magic[0] == 0x1f && magic[1] == 0x8b;
  unsigned char t[4];
  ok = ok && std::fseek(f, -4, SEEK_END) == 0 && std::fread(t, 1, 4, f) == 4;
  std::fclose(f);
  if (ok) isize = t[0] | (t[1] << 8) | (t[2] << 16) | (static_cast<std::uint64_t>(t[3]) << 24);
  return ok;
}

// The raw header's version (1 or 2) and dimensions, read here because nifticlib quietly
// turns dimensions of 0 into 1. Returns false when the file does not start like NIfTI.
bool raw_header(const std::string& path, int& version, std::int64_t dim[8]) {
  std::unique_ptr<gzFile_s, GzDeleter> gz(gzopen(path.c_str(), "rb"));
  if (!gz) return false;
  unsigned char h[540];
  const int got = gzread(gz.get(), h, sizeof h);
  if (got < 348) return false;
  std::int32_t size;
  std::memcpy(&size, h, 4);
  bool swap = false;
  if (size != 348 && size != 540) {
    size = static_cast<std::int32_t>(__builtin_bswap32(static_cast<std::uint32_t>(size)));
    swap = true;
  }
  if (size == 348) {
    version = 1;
    for (int i = 0; i < 8; ++i) {
      std::int16_t d;
      std::memcpy(&d, h + 40 + 2 * i, 2);
      dim[i] = swap ? static_cast<std::int16_t>(__builtin_bswap16(static_cast<std::uint16_t>(d))) : d;
    }
    return true;
  }
  if (size == 540 && got >= 540) {
    version = 2;
    for (int i = 0; i < 8; ++i) {
      std::int64_t d;
      std::memcpy(&d, h + 16 + 8 * i, 8);
      dim[i] = swap ? static_cast<std::int64_t>(__builtin_bswap64(static_cast<std::uint64_t>(d))) : d;
    }
    return true;
  }
  return false;
}

}  // namespace

Result<Volume> load_nifti(const std::string& path, const LoadOptions& opt) {
  auto bad = [&](const std::string& what) { return Error{ErrorCode::invalid_input, path + ": " + what}; };
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return bad(std::filesystem::exists(path, ec) ? "not a regular file" : "no such file");
  }
  nifti_set_debug_level(0);  // our messages, not nifticlib's
  std::unique_ptr<nifti_image, NimDeleter> nim(nifti_image_read(path.c_str(), 0));
  if (!nim) {
    return bad("not a readable NIfTI-1/NIfTI-2/ANALYZE file (bad header size or magic, bad gzip "
               "stream, or truncated header)");
  }
  Volume v;
  std::int64_t raw[8];
  if (!raw_header(path, v.nifti_version, raw)) {
    return bad("not a readable NIfTI-1/NIfTI-2 file (header size is neither 348 nor 540)");
  }
  // Dimensions as the file has them: dim[0] in 1..7; each used dimension >= 1; missing
  // spatial ones are 1.
  const int64_t ndim = raw[0];
  if (ndim < 1 || ndim > 7) return bad(fmt::format("dim[0] = {} (must be 1..7)", ndim));
  int64_t d[8];
  for (int i = 1; i <= 7; ++i) {
    d[i] = i <= ndim ? raw[i] : 1;
    if (d[i] < 1) return bad(fmt::format("dim[{}] = {} (dimensions must be >= 1)", i, d[i]));
    if (d[i] > (int64_t{1} << 31)) return bad(fmt::format("dim[{}] = {} is too large", i, d[i]));
  }
  std::string dtname;
  const int nbyper = supported_bytes(nim->datatype, dtname);
  if (nbyper == 0) {
    return Error{ErrorCode::unsupported,
                 path + ": datatype " + unsupported_name(nim->datatype) +
                     " is not supported (only real integer and float scalars have an isosurface)"};
  }
  v.datatype = dtname;
  // Sizes, checked before allocating: the voxels of one volume, as float, within max_bytes.
  const double vox3 = static_cast<double>(d[1]) * static_cast<double>(d[2]) * static_cast<double>(d[3]);
  double nvol = 1;
  for (int i = 4; i <= 7; ++i) nvol *= static_cast<double>(d[i]);
  if (vox3 * 4.0 > static_cast<double>(opt.max_bytes)) {
    // A header's claim, checked before allocating: bad input (exit 2), not a failed job.
    return Error{ErrorCode::invalid_input,
                 fmt::format("{}: {}x{}x{} voxels need {:.1f} GiB as float, more than the {:.1f} GiB allowed",
                             path, d[1], d[2], d[3], vox3 * 4.0 / (1 << 30),
                             static_cast<double>(opt.max_bytes) / (1 << 30))};
  }
  if (nvol > 1e9) return bad(fmt::format("{} volumes is not plausible", nvol));
  v.volumes = static_cast<int>(nvol);
  if (opt.volume < 0 || opt.volume >= v.volumes) {
    return bad(fmt::format("volume {} does not exist (the file has {}: 0..{})", opt.volume, v.volumes,
                           v.volumes - 1));
  }
  v.volume_index = opt.volume;
  const auto vol_bytes = static_cast<std::uint64_t>(vox3) * static_cast<std::uint64_t>(nbyper);
  const auto offset = static_cast<std::uint64_t>(std::max<int64_t>(nim->iname_offset, 0));
  const std::uint64_t need = offset + vol_bytes * static_cast<std::uint64_t>(opt.volume + 1);
  const std::string iname = nim->iname ? nim->iname : path;
  std::uint64_t isize = 0;
  if (gzip_isize(iname, isize)) {
    // The trailer holds the size mod 2^32: conclusive only below 4 GiB.
    if (need < (std::uint64_t{1} << 32) && isize < need && isize != 0) {
      return bad(fmt::format("the header needs {} bytes of image data but the gzip stream holds {}",
                             need, isize));
    }
  } else {
    const auto size = std::filesystem::file_size(iname, ec);
    if (ec) return bad(fmt::format("cannot read the image file {}", iname));
    if (size < need) {
      return bad(fmt::format("truncated: the header needs {} bytes of image data, {} has {}", need,
                             iname, size));
    }
  }
  // Affine: sform first, then qform, else the voxel size alone.
  auto set_affine = [&](const nifti_dmat44& m) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) v.affine[static_cast<std::size_t>(r * 4 + c)] = m.m[r][c];
  };
  for (int i = 0; i < 3; ++i) {
    const double p = nim->pixdim[i + 1];
    v.spacing[static_cast<std::size_t>(i)] = std::isfinite(p) && p > 0 ? p : 1.0;
  }
  if (nim->sform_code > 0) {
    set_affine(nim->sto_xyz);
    v.affine_source = "sform";
  } else if (nim->qform_code > 0) {
    set_affine(nim->qto_xyz);
    v.affine_source = "qform";
  } else {
    v.affine = {v.spacing[0], 0, 0, 0, 0, v.spacing[1], 0, 0, 0, 0, v.spacing[2], 0, 0, 0, 0, 1};
    v.affine_source = "pixdim";
  }
  for (double a : v.affine)
    if (!std::isfinite(a)) return bad("the " + v.affine_source + " affine is not finite");

  // Data: seek to the chosen volume, read and convert in chunks.
  std::unique_ptr<gzFile_s, GzDeleter> gz(gzopen(iname.c_str(), "rb"));
  if (!gz) return bad(fmt::format("cannot open the image file {}", iname));
  gzbuffer(gz.get(), 1 << 18);
  const std::uint64_t start = offset + vol_bytes * static_cast<std::uint64_t>(opt.volume);
  if (start > static_cast<std::uint64_t>(std::numeric_limits<z_off_t>::max()) ||
      gzseek(gz.get(), static_cast<z_off_t>(start), SEEK_SET) < 0) {
    return bad("truncated or corrupt: cannot seek to the image data");
  }
  v.nx = static_cast<int>(d[1]);
  v.ny = static_cast<int>(d[2]);
  v.nz = static_cast<int>(d[3]);
  // Not zero-filled (every voxel is written below); a large volume comes from
  // detail::big_alloc, already marked for huge pages.
  v.data.resize(v.voxels());
  const bool swap = nim->byteorder != nifti_short_order();
  // Chunks of 256 KiB: they stay in the core's cache between inflate and conversion.
  const std::size_t chunk_vox = std::max<std::size_t>((std::size_t{256} << 10) / static_cast<std::size_t>(nbyper), 1);
  PodVector<unsigned char> buf(chunk_vox * static_cast<std::size_t>(nbyper));
  // scl_slope = 0 means "no scaling" in the NIfTI standard.
  const double slope = nim->scl_slope;
  const double inter = std::isfinite(nim->scl_inter) ? nim->scl_inter : 0.0;
  const bool scale = std::isfinite(slope) && slope != 0.0 && (slope != 1.0 || inter != 0.0);
  // Converted, scaled and measured a chunk at a time, while it is in cache. Unscaled
  // integers are measured during conversion; anything else by the NaN-aware accumulator.
  RangeAccumulator range;
  double int_lo = std::numeric_limits<double>::infinity();
  double int_hi = -std::numeric_limits<double>::infinity();
  const bool integer = integer_datatype(nim->datatype);
  std::size_t done = 0;
  while (done < v.data.size()) {
    const std::size_t n = std::min(chunk_vox, v.data.size() - done);
    const auto want = static_cast<unsigned>(n * static_cast<std::size_t>(nbyper));
    const int got = gzread(gz.get(), buf.data(), want);
    if (got < 0 || static_cast<unsigned>(got) != want) {
      int errnum = 0;
      const char* msg = gzerror(gz.get(), &errnum);
      return bad(fmt::format("truncated or corrupt image data after {} of {} voxels{}", done,
                             v.data.size(), errnum != Z_OK && errnum != Z_ERRNO ? std::string(" (") + msg + ")" : ""));
    }
    float* out = v.data.data() + done;
    convert_any(nim->datatype, buf.data(), n, swap, out, int_lo, int_hi);
    if (scale)
      for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<float>(out[i] * slope + inter);
    if (!integer || scale) range.add(out, n);
    done += n;
    if (opt.progress) opt.progress(static_cast<double>(done) / static_cast<double>(v.data.size()));
  }
  range.store(v);
  if (integer && !scale && !v.data.empty()) {
    v.nan_count = 0;
    v.min_value = static_cast<float>(int_lo);
    v.max_value = static_cast<float>(int_hi);
  }
  return v;
}

}  // namespace spatia::iso
