#pragma once
// The pair loop: the one place that walks neighbour lists. A pass is a functor with
//   Acc init(i); void interact(Acc&, i, j, const Pair<D>&); void finish(i, Acc&);
// that does two-particle arithmetic only. Each i is handled by one thread, which gathers
// from its neighbours, so no two threads write the same particle.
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
void pair_loop(const std::vector<Vec<D>>& x, const NeighbourList& nl, const WendlandC2<D>& kernel,
               std::size_t begin, std::size_t end, Pass& pass) {
  // Lists reach past the support by the Verlet skin; pairs beyond it are skipped.
  const double r2max = kernel.support() * kernel.support();
#pragma omp parallel for schedule(dynamic, 128)
  for (std::size_t i = begin; i < end; ++i) {
    auto acc = pass.init(i);
    const Vec<D> xi = x[i];
    for (const std::uint32_t* it = nl.begin(i); it != nl.end(i); ++it) {
      const std::uint32_t j = *it;
      Pair<D> pr;
      pr.xij = xi - x[j];
      pr.r2 = pr.xij.squaredNorm();
      if (pr.r2 >= r2max) continue;
      const double r = std::sqrt(pr.r2);
      pr.w = kernel.W(r);
      pr.grad_w = pr.xij * kernel.F(r);
      pass.interact(acc, i, j, pr);
    }
    pass.finish(i, acc);
  }
}

}  // namespace sph
