#pragma once
// The pair loop: the one place that walks neighbour lists. A pass is a functor with
//   Acc init(i); void interact(Acc&, i, j, const Pair<D>&); void finish(i, Acc&);
// that does two-particle arithmetic only. Each i is handled by one thread, which gathers
// from its neighbours, so no two threads write the same particle.
//
// The list of i is walked in chunks of kChunk entries: the chunk's pairs within the support
// are gathered (branch-free) into small arrays, the kernel is evaluated once per pair over
// the chunk in a SIMD loop (one vector sqrt instead of a scalar one per pair), and then the
// pass accumulates pair by pair.
#include <algorithm>
#include <cstdint>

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

template <int D, class Pass>
void pair_loop(const std::vector<Vec<D>>& x, const NeighbourList& nl, const WendlandC2<D>& kernel_in,
               std::size_t begin, std::size_t end, Pass& pass) {
  constexpr int kChunk = 16;
  // A copy private to each thread (firstprivate): GCC does not vectorise the kernel loop when
  // its constants are read through a reference (they might alias the chunk arrays).
  const WendlandC2<D> kernel = kernel_in;
  // Lists reach past the support by the Verlet skin; pairs beyond it are skipped.
  const double r2max = kernel.support() * kernel.support();
#pragma omp parallel for schedule(dynamic, 128) firstprivate(kernel)
  for (std::size_t i = begin; i < end; ++i) {
    auto acc = pass.init(i);
    const Vec<D> xi = x[i];
    const std::uint32_t* list = nl.begin(i);
    const std::size_t n = nl.count(i);
    // The kernel loop runs over the whole chunk; entries past the pairs kept stay finite.
    alignas(64) double xij[D][kChunk] = {}, r2[kChunk] = {}, w[kChunk], f[kChunk];
    std::uint32_t js[kChunk];
    for (std::size_t c0 = 0; c0 < n; c0 += kChunk) {
      const int m = static_cast<int>(std::min<std::size_t>(kChunk, n - c0));
      int k = 0;  // pairs within the support so far
      for (int s = 0; s < m; ++s) {
        const std::uint32_t j = list[c0 + s];
        const Vec<D> d = xi - x[j];
        const double d2 = d.squaredNorm();
        for (int a = 0; a < D; ++a) xij[a][k] = d[a];
        r2[k] = d2;
        js[k] = j;
        k += d2 < r2max;  // kept, or overwritten by the next entry
      }
#pragma omp simd
      for (int s = 0; s < kChunk; ++s) kernel.W_F(r2[s], w[s], f[s]);
      for (int s = 0; s < k; ++s) {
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

}  // namespace sph
