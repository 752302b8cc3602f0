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

// The pairs of one i within the support, as arrays: pair s is (i, j[s]).
template <int D>
struct PairBlock {
  int n;                    // pairs
  const std::uint32_t* j;
  const double* xij[D];     // xij[a][s]: component a of x_i - x_j
  const double* r2;
  const double* w;          // W_ij
  const double* f;          // F_ij: grad_i W_ij = x_ij F_ij
};

template <class Pass, int D>
concept BlockPass = requires(const Pass& p, typename Pass::Acc& a, const PairBlock<D>& b) {
  p.interact_block(a, std::size_t{0}, b);
};

template <int D, class Pass>
void pair_loop(const std::vector<Vec<D>>& x, const NeighbourList& nl, const WendlandC2<D>& kernel_in,
               std::size_t begin, std::size_t end, Pass& pass) {
  // Lists reach past the support by the Verlet skin; pairs beyond it are skipped.
  const double r2max = kernel_in.support() * kernel_in.support();
  const std::size_t cap = nl.stride();
#pragma omp parallel
  {
    // A copy private to each thread: GCC does not vectorise the kernel loop when its
    // constants are read through a reference (they might alias the pair arrays).
    const WendlandC2<D> kernel = kernel_in;
    std::vector<double> buffer((D + 3) * cap);
    std::vector<std::uint32_t> js(cap);
    double* xij[D];
    for (int a = 0; a < D; ++a) xij[a] = buffer.data() + a * cap;
    double* r2 = buffer.data() + D * cap;
    double* w = r2 + cap;
    double* f = w + cap;
#pragma omp for schedule(dynamic, 128)
    for (std::size_t i = begin; i < end; ++i) {
      auto acc = pass.init(i);
      const Vec<D> xi = x[i];
      const std::uint32_t* list = nl.begin(i);
      const std::size_t m = nl.count(i);
      int n = 0;  // pairs within the support so far
      for (std::size_t s = 0; s < m; ++s) {
        const std::uint32_t j = list[s];
        const Vec<D> d = xi - x[j];
        const double d2 = d.squaredNorm();
        for (int a = 0; a < D; ++a) xij[a][n] = d[a];
        r2[n] = d2;
        js[n] = j;
        n += d2 < r2max;  // kept, or overwritten by the next entry
      }
#pragma omp simd
      for (int s = 0; s < n; ++s) kernel.W_F(r2[s], w[s], f[s]);
      if constexpr (BlockPass<Pass, D>) {
        PairBlock<D> b{n, js.data(), {}, r2, w, f};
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
