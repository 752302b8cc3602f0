#pragma once
// The pair loop: the one place that walks neighbour lists. A pass is a functor with
//   Acc init(i); void interact(Acc&, i, j, const Pair<D>&); void finish(i, Acc&);
// that does two-particle arithmetic only. Each i is handled by one thread, which gathers
// from its neighbours, so no two threads write the same particle.
//
// For each i, the pairs of its list within the support are first gathered (branch-free) into
// arrays private to the thread, and the kernel is evaluated once per pair over them in a SIMD
// loop (one vector sqrt instead of a scalar one per pair). The pass then accumulates: pair
// by pair through interact(), or, for the passes that carry most of the work, over all the
// pairs of i at once through interact_block(), written so that the sum over the pairs
// vectorises as well (one SIMD lane per pair, one horizontal reduction per i).
//
// A block pass may read the fields of j from Records: per-particle rows of W doubles that the
// solver packs before the pass. The pair loop then loads the rows of i's pairs whole and
// transposes them to one array per field (PairBlock::field), which the pass reads like the
// pair geometry. That replaces one AVX-512 gather per field and 8 pairs, which costs more
// than loading the rows whole and transposing them.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/kernel.hpp"
#include "core/neighbours.hpp"
#include "core/types.hpp"

namespace sph {

template <int D>
struct Pair {
  Vec<D> xij;     // x_i - x_j
  double r2;      // |x_ij|^2
  double w;       // W_ij
  Vec<D> grad_w;  // grad_i W_ij
};

// The pairs of one i within the support, as arrays: pair s is (i, j[s]).
template <int D>
struct PairBlock {
  int n;                    // pairs
  const std::uint32_t* j;
  const double* xij[D];     // xij[a][s]: component a of x_i - x_j
  const double* r2;
  const double* w;          // W_ij
  const double* f;          // F_ij: grad_i W_ij = x_ij F_ij
  const double* const* field = nullptr;  // field[k][s]: field k of j's record (record passes)
};

template <class Pass, int D>
concept BlockPass = requires(const Pass& p, typename Pass::Acc& a, const PairBlock<D>& b) {
  p.interact_block(a, std::size_t{0}, b);
};

template <class Pass>
concept RecordPass = requires(const Pass& p) {
  { Pass::kRecordWidth } -> std::convertible_to<int>;
  { p.records } -> std::convertible_to<const double*>;
};

// out[k * room + s] = rec[js[s] * W + k] for the pairs s < n, and for the pairs up to the next
// multiple of the vector width (8; 4 on AVX2), whose js must be valid rows too: the pair loop's
// js starts zeroed, and select_within writes only valid rows or zeros to it.
template <int W>
  requires(W % 8 == 0)
inline void transpose_records(const double* rec, const std::uint32_t* js, int n, double* out, std::size_t room) {
#ifdef SPH_SELECT_AVX512
  for (int s = 0; s < n; s += 8) {
    for (int h = 0; h < W; h += 8) {
      __m512d r[8];
      for (int t = 0; t < 8; ++t) r[t] = _mm512_load_pd(rec + std::size_t{js[s + t]} * W + h);
      // 8 x 8 transpose: pairs of rows, then 128-bit and 256-bit lanes.
      __m512d a[8], b[8];
      for (int t = 0; t < 4; ++t) {
        a[2 * t] = _mm512_unpacklo_pd(r[2 * t], r[2 * t + 1]);
        a[2 * t + 1] = _mm512_unpackhi_pd(r[2 * t], r[2 * t + 1]);
      }
      for (int t = 0; t < 2; ++t) {
        b[4 * t + 0] = _mm512_shuffle_f64x2(a[4 * t + 0], a[4 * t + 2], 0x88);
        b[4 * t + 1] = _mm512_shuffle_f64x2(a[4 * t + 1], a[4 * t + 3], 0x88);
        b[4 * t + 2] = _mm512_shuffle_f64x2(a[4 * t + 0], a[4 * t + 2], 0xdd);
        b[4 * t + 3] = _mm512_shuffle_f64x2(a[4 * t + 1], a[4 * t + 3], 0xdd);
      }
      double* o = out + std::size_t(h) * room + s;
      // Column c (field h + c of the 8 pairs) is in b[c % 4] and b[c % 4 + 4]: their even
      // 128-bit lanes for c < 4, their odd ones for c >= 4.
      for (int c = 0; c < 4; ++c) {
        _mm512_storeu_pd(o + c * room, _mm512_shuffle_f64x2(b[c], b[c + 4], 0x88));
        _mm512_storeu_pd(o + (c + 4) * room, _mm512_shuffle_f64x2(b[c], b[c + 4], 0xdd));
      }
    }
  }
#elif defined(SPH_SELECT_AVX2)
  // 4 x 4 blocks: four rows' fields h..h+3 loaded whole, pairs of rows interleaved, then their
  // 128-bit halves exchanged. The pairs up to the next multiple of 4 need valid rows.
  for (int s = 0; s < n; s += 4) {
    const double* row[4];
    for (int t = 0; t < 4; ++t) row[t] = rec + std::size_t{js[s + t]} * W;
    for (int h = 0; h < W; h += 4) {
      const __m256d r0 = _mm256_load_pd(row[0] + h), r1 = _mm256_load_pd(row[1] + h);
      const __m256d r2 = _mm256_load_pd(row[2] + h), r3 = _mm256_load_pd(row[3] + h);
      const __m256d lo01 = _mm256_unpacklo_pd(r0, r1), hi01 = _mm256_unpackhi_pd(r0, r1);
      const __m256d lo23 = _mm256_unpacklo_pd(r2, r3), hi23 = _mm256_unpackhi_pd(r2, r3);
      double* o = out + std::size_t(h) * room + s;
      _mm256_storeu_pd(o, _mm256_permute2f128_pd(lo01, lo23, 0x20));
      _mm256_storeu_pd(o + room, _mm256_permute2f128_pd(hi01, hi23, 0x20));
      _mm256_storeu_pd(o + 2 * room, _mm256_permute2f128_pd(lo01, lo23, 0x31));
      _mm256_storeu_pd(o + 3 * room, _mm256_permute2f128_pd(hi01, hi23, 0x31));
    }
  }
#else
  for (int k = 0; k < W; ++k)
    for (int s = 0; s < n; ++s) out[k * room + s] = rec[std::size_t{js[s]} * W + k];
#endif
}

// Runs over i in [begin, end), or with `subset` over i = subset[k] for k in [begin, end).
template <int D, class Pass>
void pair_loop(std::type_identity_t<Points<D>> x, const NeighbourList& nl, const WendlandC2<D>& kernel_in,
               std::size_t begin, std::size_t end, Pass& pass, const std::uint32_t* subset = nullptr) {
  // Lists reach past the support by the Verlet skin; pairs beyond it are skipped.
  const double r2max = kernel_in.support() * kernel_in.support();
  const std::size_t cap = nl.stride();
#pragma omp parallel
  {
    // A copy private to each thread: GCC does not vectorise the kernel loop when its
    // constants are read through a reference (they might alias the pair arrays).
    const WendlandC2<D> kernel = kernel_in;
    const std::size_t room = cap + 8;  // select_within stores whole vectors
    std::vector<double> buffer((D + 3) * room);
    std::vector<double> fields;  // record passes: field k of pair s at k * room + s
    const double* field[64];
    if constexpr (RecordPass<Pass>) {
      static_assert(Pass::kRecordWidth <= 64);
      fields.resize(Pass::kRecordWidth * room);
      for (int k = 0; k < Pass::kRecordWidth; ++k) field[k] = fields.data() + k * room;
    }
    std::vector<std::uint32_t> js(room);
    double* xij[D];
    for (int a = 0; a < D; ++a) xij[a] = buffer.data() + a * room;
    double* r2 = buffer.data() + D * room;
    double* w = r2 + room;
    double* f = w + room;
#pragma omp for schedule(dynamic, 128)
    for (std::size_t k = begin; k < end; ++k) {
      const std::size_t i = subset ? subset[k] : k;
      // The list rows are 1-2 KB apart (a fixed stride): fetch a later row ahead of its turn.
      if (k + 2 < end) {
        const std::size_t ahead = subset ? subset[k + 2] : k + 2;
        const char* row = reinterpret_cast<const char*>(nl.begin(ahead));
        const std::size_t bytes = nl.count(ahead) * sizeof(std::uint32_t);
        for (std::size_t b = 0; b < bytes; b += 64) __builtin_prefetch(row + b);
      }
      auto acc = pass.init(i);
      // The short lists of walls stay on the plain loop: the vector stores of the SIMD one
      // cost more than they save there (walls 4.8% -> 7.2% of the dam break's step).
      const int n = BlockPass<Pass, D>
                        ? select_within<D, true>(x[i], x, nl.begin(i), static_cast<int>(nl.count(i)), r2max,
                                                 js.data(), xij, r2)
                        : select_within_scalar<D, true>(x[i], x, nl.begin(i), static_cast<int>(nl.count(i)),
                                                        r2max, js.data(), xij, r2);
#pragma omp simd
      for (int s = 0; s < n; ++s) kernel.W_F(r2[s], w[s], f[s]);
      if constexpr (BlockPass<Pass, D>) {
        PairBlock<D> b{n, js.data(), {}, r2, w, f};
        if constexpr (RecordPass<Pass>) {
          transpose_records<Pass::kRecordWidth>(pass.records, js.data(), n, fields.data(), room);
          b.field = field;
        }
        for (int a = 0; a < D; ++a) b.xij[a] = xij[a];
        pass.interact_block(acc, i, b);
      } else {
        for (int s = 0; s < n; ++s) {
          Pair<D> pr;
          for (int a = 0; a < D; ++a) pr.xij[a] = xij[a][s];
          pr.r2 = r2[s];
          pr.w = w[s];
          pr.grad_w = pr.xij * f[s];
          pass.interact(acc, i, js[s], pr);
        }
      }
      pass.finish(i, acc);
    }
  }
}

}  // namespace sph
