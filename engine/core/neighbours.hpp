#pragma once
// Cell-linked-list neighbour search, O(N). Cells have the kernel support 2h as their edge,
// so the neighbours of a particle lie in its own cell and the 3^D around it. The search
// fills a fixed-stride neighbour list (j indices with r_ij < 2h, j != i) for a range of
// particles, which every pass then reads: the pair loop exists once (pair_loop.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "core/types.hpp"

#if defined(__AVX512F__) && defined(__AVX512VL__)
#include <immintrin.h>
#define SPH_SELECT_AVX512 1
#elif defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define SPH_SELECT_AVX2 1
#endif

namespace sph {

// Per-particle rows of W doubles, the array 64-byte aligned.
template <int W>
class Records {
 public:
  static constexpr int width = W;
  void resize(std::size_t n) {
    if (store_.size() < n * W + 8) store_.resize(n * W + 8);
    const auto a = reinterpret_cast<std::uintptr_t>(store_.data());
    data_ = store_.data() + ((64 - a % 64) % 64) / sizeof(double);
  }
  double* row(std::size_t j) { return data_ + j * W; }
  const double* data() const { return data_; }

 private:
  std::vector<double> store_;
  double* data_ = nullptr;
};

// Coordinates as rows of `stride` doubles: a Vec<D> array (stride D), or PaddedPoints.
template <int D>
struct Points {
  const double* x;
  int stride;
  Points(const std::vector<Vec<D>>& v) : x(reinterpret_cast<const double*>(v.data())), stride(D) {}
  Points(const double* x_, int stride_) : x(x_), stride(stride_) {}
  const double* operator[](std::size_t i) const { return x + i * stride; }
};

// The coordinates as the SIMD selection reads them: in 3D a copy with 4 doubles per point
// (x, y, z, 0), so that it loads a point whole (one 32-byte load) instead of gathering its
// coordinates one by one; in 2D the Vec<2> array itself, which has that layout already.
// assign() again whenever the positions change (the 2D view reads x where it stands).
template <int D>
class PaddedPoints {
 public:
  static constexpr int stride = D == 3 ? 4 : D;
  void assign(const std::vector<Vec<D>>& x) {
    if constexpr (D == 2) {
      view_ = Points<D>(x);
    } else {
      rows_.resize(x.size());
#pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < x.size(); ++i) {
        double* o = rows_.row(i);
        for (int a = 0; a < D; ++a) o[a] = x[i][a];
        o[D] = 0.0;
      }
      view_ = Points<D>(rows_.data(), stride);
    }
  }
  Points<D> view() const { return view_; }

 private:
  Records<4> rows_;  // 3D only
  Points<D> view_{nullptr, stride};
};

#ifdef SPH_SELECT_AVX2
namespace avx2 {
// For each mask of 4 lanes, the permutations (of 8 32-bit lanes) that move the set lanes to the
// front in order: of 4 doubles (two 32-bit lanes each), and of 4 indices (lanes past the kept
// ones take lane 4, a zero).
struct Compress {
  alignas(32) std::int32_t doubles[8];
  alignas(32) std::int32_t ints[8];
};
constexpr std::array<Compress, 16> compress_table() {
  std::array<Compress, 16> t{};
  for (int mask = 0; mask < 16; ++mask) {
    int k = 0;
    for (int l = 0; l < 4; ++l)
      if (mask >> l & 1) {
        t[mask].doubles[2 * k] = 2 * l, t[mask].doubles[2 * k + 1] = 2 * l + 1;
        t[mask].ints[k++] = l;
      }
    for (; k < 8; ++k) t[mask].ints[k] = 4;
  }
  return t;
}
alignas(32) inline constexpr std::array<Compress, 16> kCompress = compress_table();
// The first `live` 32-bit lanes set (live >= 4: all).
inline __m128i lanes_below(int live) {
  return _mm_cmpgt_epi32(_mm_set1_epi32(live), _mm_setr_epi32(0, 1, 2, 3));
}
}  // namespace avx2
#endif

// The selection at the heart of every neighbour walk: of the points j = idx[s], s < m, those
// within sqrt(r2max) of xi, in their order. Writes their indices to js and, with Geometry,
// x_i - x_j to xij[a] and |x_i - x_j|^2 to r2; returns how many. Every output needs room for
// m + 8 entries: the SIMD version stores whole vectors past the last kept entry, and writes
// only kept indices or zeros to js, so a js that started zeroed holds valid rows everywhere.
//
// select_within_scalar is the plain loop; select_within uses AVX-512 where the build targets
// it: eight entries at a time, the coordinates loaded (rows of 4) or gathered, the kept lanes
// compressed to the front of each vector and stored whole. On AVX2 it takes four entries at a
// time and compresses them by a permutation from a table of the 16 masks. All keep the same
// entries, in the same order, with the same x_ij and r2 (tested).
template <int D, bool Geometry>
inline int select_within_scalar(const double* xi, Points<D> x, const std::uint32_t* idx, int m, double r2max,
                                std::uint32_t* js, double* const* xij, double* r2) {
  int n = 0;
  for (int s = 0; s < m; ++s) {
    const std::uint32_t j = idx[s];
    // In Eigen's form, which GCC rounds as the SIMD version does.
    const Vec<D> d = Eigen::Map<const Vec<D>>(xi) - Eigen::Map<const Vec<D>>(x[j]);
    if constexpr (Geometry)
      for (int a = 0; a < D; ++a) xij[a][n] = d[a];
    const double d2 = d.squaredNorm();
    if constexpr (Geometry) r2[n] = d2;
    js[n] = j;
    n += d2 < r2max;  // kept, or overwritten by the next entry
  }
  return n;
}

template <int D, bool Geometry>
inline int select_within(const double* xi, Points<D> x, const std::uint32_t* idx, int m, double r2max,
                         std::uint32_t* js, double* const* xij, double* r2) {
#ifdef SPH_SELECT_AVX512
  const __m512d r2v = _mm512_set1_pd(r2max);
  __m512d xiv[D];
  for (int a = 0; a < D; ++a) xiv[a] = _mm512_set1_pd(xi[a]);
  const bool rows4 = D == 3 && x.stride == 4;
  const __m256i stride = _mm256_set1_epi32(x.stride);
  int n = 0;
  for (int s = 0; s < m; s += 8) {
    const __mmask8 live = m - s >= 8 ? __mmask8(0xFF) : __mmask8((1u << (m - s)) - 1u);
    const __m256i jj = _mm256_maskz_loadu_epi32(live, idx + s);  // 0 (a valid row) past m
    __m512d d[D];
    if (rows4) {
      // Eight rows (x, y, z, 0) loaded whole and transposed: [r_t | r_t+4] for t < 4, then
      // the pairs of rows interleaved and the coordinates picked out.
      alignas(32) std::uint32_t jv[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(jv), jj);
      __m512d A[4];
      for (int t = 0; t < 4; ++t)
        A[t] = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_load_pd(x.x + std::size_t{jv[t]} * 4)),
                                  _mm256_load_pd(x.x + std::size_t{jv[t + 4]} * 4), 1);
      const __m512d lo01 = _mm512_unpacklo_pd(A[0], A[1]), hi01 = _mm512_unpackhi_pd(A[0], A[1]);
      const __m512d lo23 = _mm512_unpacklo_pd(A[2], A[3]), hi23 = _mm512_unpackhi_pd(A[2], A[3]);
      const __m512i first = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
      const __m512i second = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
      d[0] = _mm512_sub_pd(xiv[0], _mm512_permutex2var_pd(lo01, first, lo23));
      d[1] = _mm512_sub_pd(xiv[1], _mm512_permutex2var_pd(hi01, first, hi23));
      d[D - 1] = _mm512_sub_pd(xiv[D - 1], _mm512_permutex2var_pd(lo01, second, lo23));
    } else {
      const __m256i jS = _mm256_mullo_epi32(jj, stride);  // 32-bit offsets: stride j < 2^31
      for (int a = 0; a < D; ++a)
        d[a] = _mm512_sub_pd(xiv[a], _mm512_mask_i32gather_pd(_mm512_setzero_pd(), live, jS, x.x + a, 8));
    }
    // As Eigen's squaredNorm() rounds it with GCC here: d0^2 + d1^2, then + d2^2 fused. The
    // sums of the passes then match the plain loop's to the bit (tested). The explicit
    // rounding keeps GCC from fusing the first product into the sum (it contracts the plain
    // _mm512_mul_pd and _mm512_add_pd, which it implements as vector operators).
    constexpr int kNearest = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
    __m512d d2 = _mm512_add_round_pd(_mm512_mul_round_pd(d[0], d[0], kNearest),
                                     _mm512_mul_round_pd(d[1], d[1], kNearest), kNearest);
    if constexpr (D == 3) d2 = _mm512_fmadd_pd(d[2], d[2], d2);
    const __mmask8 keep = _mm512_mask_cmp_pd_mask(live, d2, r2v, _CMP_LT_OQ);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(js + n), _mm256_maskz_compress_epi32(keep, jj));
    if constexpr (Geometry) {
      for (int a = 0; a < D; ++a) _mm512_storeu_pd(xij[a] + n, _mm512_maskz_compress_pd(keep, d[a]));
      _mm512_storeu_pd(r2 + n, _mm512_maskz_compress_pd(keep, d2));
    }
    n += __builtin_popcount(keep);
  }
  return n;
#elif defined(SPH_SELECT_AVX2)
  const __m256d r2v = _mm256_set1_pd(r2max);
  __m256d xiv[D];
  for (int a = 0; a < D; ++a) xiv[a] = _mm256_set1_pd(xi[a]);
  const bool rows4 = D == 3 && x.stride == 4;
  int n = 0;
  for (int s = 0; s < m; s += 4) {
    const int live = m - s >= 4 ? 0xF : (1 << (m - s)) - 1;
    const __m128i jj = _mm_maskload_epi32(reinterpret_cast<const int*>(idx + s), avx2::lanes_below(m - s));
    alignas(16) std::uint32_t jv[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(jv), jj);  // 0 (a valid row) past m
    __m256d d[D];
    if (rows4) {
      // Four rows (x, y, z, 0) transposed: pairs of rows interleaved, then their 128-bit halves.
      __m256d r[4];
      for (int t = 0; t < 4; ++t) r[t] = _mm256_load_pd(x.x + std::size_t{jv[t]} * 4);
      const __m256d lo01 = _mm256_unpacklo_pd(r[0], r[1]), hi01 = _mm256_unpackhi_pd(r[0], r[1]);
      const __m256d lo23 = _mm256_unpacklo_pd(r[2], r[3]), hi23 = _mm256_unpackhi_pd(r[2], r[3]);
      d[0] = _mm256_sub_pd(xiv[0], _mm256_permute2f128_pd(lo01, lo23, 0x20));
      d[1] = _mm256_sub_pd(xiv[1], _mm256_permute2f128_pd(hi01, hi23, 0x20));
      d[D - 1] = _mm256_sub_pd(xiv[D - 1], _mm256_permute2f128_pd(lo01, lo23, 0x31));
    } else {
      for (int a = 0; a < D; ++a) {
        const double* c = x.x + a;
        const std::size_t st = x.stride;
        d[a] = _mm256_sub_pd(xiv[a], _mm256_setr_pd(c[jv[0] * st], c[jv[1] * st], c[jv[2] * st], c[jv[3] * st]));
      }
    }
    // Rounded as the plain loop's squaredNorm(): d0^2 + d1^2, each product rounded (the empty
    // asm keeps GCC from fusing one into the sum), then + d2^2 fused.
    __m256d p0 = _mm256_mul_pd(d[0], d[0]), p1 = _mm256_mul_pd(d[1], d[1]);
    asm("" : "+x"(p0), "+x"(p1));
    __m256d d2 = _mm256_add_pd(p0, p1);
    if constexpr (D == 3) d2 = _mm256_fmadd_pd(d[2], d[2], d2);
    const int keep = _mm256_movemask_pd(_mm256_cmp_pd(d2, r2v, _CMP_LT_OQ)) & live;
    const __m256i perm = _mm256_load_si256(reinterpret_cast<const __m256i*>(avx2::kCompress[keep].doubles));
    // the indices with zeros above them, so that the lanes past the kept ones read row 0
    const __m256i jz = _mm256_inserti128_si256(_mm256_setzero_si256(), jj, 0);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(js + n),
                     _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(
                         jz, _mm256_load_si256(reinterpret_cast<const __m256i*>(avx2::kCompress[keep].ints)))));
    if constexpr (Geometry) {
      for (int a = 0; a < D; ++a)
        _mm256_storeu_pd(xij[a] + n, _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(d[a]), perm)));
      _mm256_storeu_pd(r2 + n, _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(d2), perm)));
    }
    n += __builtin_popcount(keep);
  }
  return n;
#else
  return select_within_scalar<D, Geometry>(xi, x, idx, m, r2max, js, xij, r2);
#endif
}

template <int D>
class CellGrid {
 public:
  // Bins all points in cells of half the interaction radius; the neighbours of a point lie
  // in the 5^D cells around its own (fewer candidates than 3^D cells of the full radius).
  // Cells sit on a lattice anchored at the origin, whatever the points' extent, and with
  // `key` the points of a cell are ordered by it: then the candidates of a point come in the
  // same order whichever subset of the points (one rank's, with its halo) is binned.
  void build(const std::vector<Vec<D>>& x, double radius, const std::vector<std::uint64_t>* key = nullptr) {
    cell_size_ = radius / kPerRadius;
    const std::size_t n = x.size();
    Vec<D> lo = Vec<D>::Constant(1e300), hi = Vec<D>::Constant(-1e300);
    for (std::size_t i = 0; i < n; ++i) {
      lo = lo.cwiseMin(x[i]);
      hi = hi.cwiseMax(x[i]);
    }
    if (n == 0) { lo.setZero(); hi.setZero(); }
    std::size_t ncell = 1;
    for (int a = 0; a < D; ++a) {
      const double extent = hi[a] - lo[a];
      if (!(extent < 1e6 * cell_size_) || !(std::abs(lo[a]) < 1e9 * cell_size_))
        throw std::runtime_error("cell grid: domain too large or not finite");
      origin_[a] = lattice(lo[a]);
      dims_[a] = static_cast<int>(lattice(hi[a]) - origin_[a]) + 1;
      ncell *= static_cast<std::size_t>(dims_[a]);
    }
    cell_of_.resize(n);
    cell_start_.assign(ncell + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
      cell_of_[i] = static_cast<std::uint32_t>(cell_index(x[i]));
      ++cell_start_[cell_of_[i] + 1];
    }
    for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
    sorted_.resize(n);
    std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) sorted_[fill[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
    if (key) {
      const auto& k = *key;
#pragma omp parallel for schedule(static)
      for (std::size_t c = 0; c < ncell; ++c)
        std::sort(sorted_.begin() + cell_start_[c], sorted_.begin() + cell_start_[c + 1],
                  [&](std::uint32_t a, std::uint32_t b) { return k[a] < k[b]; });
    }
    marked_.clear();
  }

  std::size_t cell_index(const Vec<D>& xi) const {
    std::size_t c = 0;
    for (int a = D - 1; a >= 0; --a)
      c = c * static_cast<std::size_t>(dims_[a]) + static_cast<std::size_t>(coord(xi, a));
    return c;
  }

  // Calls f(j) for every point j in the cells within the interaction radius of xi's cell.
  template <class F>
  void for_each_candidate(const Vec<D>& xi, F&& f) const {
    for_each_run(xi, [&](const std::uint32_t* run, std::size_t m) {
      for (std::size_t s = 0; s < m; ++s) f(run[s]);
    });
  }
  // The same candidates as runs: f(run, m) for the m points run[0..m) of each row of cells.
  template <class F>
  void for_each_run(const Vec<D>& xi, F&& f) const {
    for_each_row(xi, [&](std::size_t c0, std::size_t c1) {
      const std::uint32_t s0 = cell_start_[c0];
      f(sorted_.data() + s0, std::size_t{cell_start_[c1 + 1] - s0});
    });
  }

  // Marks the cells that hold a point i with flag(i); then stencil_marked(x) tells whether
  // any cell around x is marked (to skip points with nothing of interest nearby).
  template <class Flag>
  void mark(Flag&& flag) {
    marked_.assign(cell_start_.size() - 1, 0);
    for (std::size_t i = 0; i < cell_of_.size(); ++i)
      if (flag(i)) marked_[cell_of_[i]] = 1;
  }
  bool stencil_marked(const Vec<D>& xi) const {
    bool any = false;
    for_each_row(xi, [&](std::size_t c0, std::size_t c1) {
      for (std::size_t c = c0; c <= c1 && !any; ++c) any = marked_[c];
    });
    return any;
  }

  // Points in cell order: a permutation that makes memory access local.
  const std::vector<std::uint32_t>& cell_order() const { return sorted_; }

 private:
  static constexpr int kPerRadius = 2;

  std::int64_t lattice(double xa) const { return static_cast<std::int64_t>(std::floor(xa / cell_size_)); }
  int coord(const Vec<D>& xi, int a) const {
    return static_cast<int>(std::clamp<std::int64_t>(lattice(xi[a]) - origin_[a], 0, dims_[a] - 1));
  }

  // Calls row(c0, c1) for each run of contiguous cells [c0, c1] of the stencil.
  template <class Row>
  void for_each_row(const Vec<D>& xi, Row&& row) const {
    constexpr int R = kPerRadius;
    std::array<int, D> k;
    for (int a = 0; a < D; ++a) k[a] = coord(xi, a);
    const int x0 = std::max(k[0] - R, 0), x1 = std::min(k[0] + R, dims_[0] - 1);
    if constexpr (D == 2) {
      for (int b = std::max(k[1] - R, 0); b <= std::min(k[1] + R, dims_[1] - 1); ++b) {
        const std::size_t base = static_cast<std::size_t>(b) * dims_[0];
        row(base + x0, base + x1);
      }
    } else {
      for (int c = std::max(k[2] - R, 0); c <= std::min(k[2] + R, dims_[2] - 1); ++c)
        for (int b = std::max(k[1] - R, 0); b <= std::min(k[1] + R, dims_[1] - 1); ++b) {
          const std::size_t base = (static_cast<std::size_t>(c) * dims_[1] + b) * dims_[0];
          row(base + x0, base + x1);
        }
    }
  }

  double cell_size_ = 1.0;
  std::array<std::int64_t, D> origin_{};
  std::array<int, D> dims_{};
  std::vector<std::uint32_t> cell_of_;
  std::vector<std::uint32_t> cell_start_;
  std::vector<std::uint32_t> sorted_;
  std::vector<char> marked_;
};

// Neighbour lists of the particles i in [first, last): j indices (any j) with
// |x_i - x_j| < radius, j != i, for which accept(i, j) holds.
class NeighbourList {
 public:
  std::size_t count(std::size_t i) const { return count_[i - first_]; }
  const std::uint32_t* begin(std::size_t i) const { return &list_[(i - first_) * stride_]; }
  const std::uint32_t* end(std::size_t i) const { return begin(i) + count_[i - first_]; }
  std::size_t size() const { return count_.size(); }
  std::size_t stride() const { return stride_; }  // no list is longer
  std::size_t total() const {
    std::size_t s = 0;
    for (auto c : count_) s += c;
    return s;
  }
  // Rows with at least one entry.
  std::size_t nonempty() const {
    return static_cast<std::size_t>(std::count_if(count_.begin(), count_.end(), [](auto c) { return c > 0; }));
  }

  template <int D, class Accept>
  void build(const CellGrid<D>& grid, std::type_identity_t<Points<D>> x, std::size_t first,
             std::size_t last, double radius, Accept&& accept) {
    build(grid, x, first, last, radius, accept, [](std::size_t) { return true; });
  }

  // As above; particles i with query(i) false get an empty list without a search.
  template <int D, class Accept, class Query>
  void build(const CellGrid<D>& grid, std::type_identity_t<Points<D>> x, std::size_t first,
             std::size_t last, double radius, Accept&& accept, Query&& query) {
    const double r2max = radius * radius;
    first_ = first;
    const std::size_t n_query = last - first;
    count_.assign(n_query, 0);
    for (;;) {
      list_.resize(n_query * stride_);
      bool overflow = false;
#pragma omp parallel reduction(|| : overflow)
      {
      std::vector<std::uint32_t> near;  // the candidates of one run within the radius
#pragma omp for schedule(dynamic, 256)
      for (std::size_t q = 0; q < n_query; ++q) {
        const std::size_t i = first + q;
        std::uint32_t c = 0;
        std::uint32_t* out = &list_[q * stride_];
        if (!query(i)) { count_[q] = 0; continue; }
        Vec<D> xi;
        for (int a = 0; a < D; ++a) xi[a] = x[i][a];
        const std::uint32_t cap = static_cast<std::uint32_t>(stride_);
        grid.for_each_run(xi, [&](const std::uint32_t* run, std::size_t m) {
          if (near.size() < m + 8) near.resize(m + 8);
          const int k = select_within<D, false>(xi.data(), x, run, static_cast<int>(m), r2max, near.data(),
                                                nullptr, nullptr);
          for (int t = 0; t < k; ++t) {
            const std::uint32_t j = near[t];
            if (j == i || !accept(i, j)) continue;
            if (c < cap) out[c] = j;
            ++c;
          }
        });
        if (c > cap) overflow = true;
        count_[q] = std::min(c, cap);
      }
      }
      if (!overflow) return;
      stride_ *= 2;  // a dense clump: grow the lists and search again
    }
  }

  void set_initial_stride(std::size_t s) { stride_ = s; }

 private:
  std::size_t stride_ = 64;
  std::size_t first_ = 0;
  std::vector<std::uint32_t> count_;
  std::vector<std::uint32_t> list_;
};

}  // namespace sph
