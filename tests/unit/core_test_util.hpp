#pragma once
// Shared helpers of the numerical-core unit tests: lattices, particle sets, neighbour lists
// and the passes of engine/core run on them the way solver.hpp runs them.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstddef>
#include <functional>
#include <random>
#include <vector>

#include <omp.h>

#include "core/kernel.hpp"
#include "core/neighbours.hpp"
#include "core/pair_loop.hpp"
#include "core/particles.hpp"
#include "core/passes.hpp"
#include "core/rheology.hpp"
#include "core/types.hpp"

namespace sph::test {

// OpenMP on one thread for the scope: a run of one or a few particles gains nothing from
// threads but their fork/join cost (large on a loaded machine).
struct SerialRegion {
  int threads = omp_get_max_threads();
  SerialRegion() { omp_set_num_threads(1); }
  ~SerialRegion() { omp_set_num_threads(threads); }
};

// n^D lattice points k * dx, k in [0, n)^D, optionally jittered uniformly by +-jitter*dx.
template <int D>
std::vector<Vec<D>> lattice(int n, double dx, double jitter = 0.0, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec<D>> x;
  const int total = D == 2 ? n * n : n * n * n;
  x.reserve(static_cast<std::size_t>(total));
  for (int k = 0; k < total; ++k) {
    Vec<D> p;
    int r = k;
    for (int a = 0; a < D; ++a) {
      p[a] = (r % n) * dx;
      r /= n;
    }
    if (jitter > 0.0)
      for (int a = 0; a < D; ++a) p[a] += jitter * dx * u(rng);
    x.push_back(p);
  }
  return x;
}

// Index of the lattice point k (per axis) in lattice<D>(n, ...).
template <int D>
std::size_t lattice_index(int n, const std::array<int, D>& k) {
  std::size_t idx = 0;
  for (int a = D - 1; a >= 0; --a) idx = idx * static_cast<std::size_t>(n) + static_cast<std::size_t>(k[a]);
  return idx;
}

// Material particles only (no walls, no ghosts), every array sized as the solver sizes them.
// Masses are rho(x) dx^D, so that the volumes m/rho are dx^D.
template <int D>
Particles<D> make_particles(const std::vector<Vec<D>>& x, double dx,
                            const std::function<double(const Vec<D>&)>& rho,
                            const std::function<Vec<D>(const Vec<D>&)>& v) {
  Particles<D> P;
  P.resize_all(x.size());
  P.n_material = x.size();
  P.n_wall = 0;
  P.resize_material_state();
  const double vol = std::pow(dx, D);
  for (std::size_t i = 0; i < x.size(); ++i) {
    P.x[i] = x[i];
    P.rho[i] = rho(x[i]);
    P.v[i] = v(x[i]);
    P.mass[i] = P.rho[i] * vol;
    P.p[i] = 0.0;
    P.sigma[i].setZero();
    P.grad_rho[i].setZero();
    P.x_n[i] = P.x[i];
    P.v_n[i] = P.v[i];
    P.rho_n[i] = P.rho[i];
    P.id[i] = static_cast<std::int64_t>(i);
  }
  return P;
}

// Neighbour list of the material particles [first, last) (default: all of them), as
// Solver::find_neighbours builds it.
template <int D>
NeighbourList neighbours_of(const Particles<D>& P, double support, std::size_t first = 0,
                            std::size_t last = static_cast<std::size_t>(-1)) {
  CellGrid<D> grid;
  grid.build(P.x, support);
  NeighbourList nl;
  nl.build(grid, P.x, first, std::min(last, P.n_material), support,
           [](std::size_t, std::size_t) { return true; });
  return nl;
}

// The derived per-particle arrays the passes read (m/rho, sigma/rho^2), refreshed the way
// Solver refreshes them before each pass, when this version of Particles has them.
template <int D>
void before_gradient_pass(Particles<D>& P) {
  if constexpr (requires { P.refresh_volume(); }) P.refresh_volume();
}
template <int D>
void before_force_pass(Particles<D>& P) {
  if constexpr (requires { P.refresh_sigma_rho2(); }) P.refresh_sigma_rho2();
}

// Pass 1 (GradientPass) over the material particles [first, last) of the list.
template <int D, class Rheology>
void run_gradient_pass(Particles<D>& P, const NeighbourList& nl, const WendlandC2<D>& kernel,
                       const LinearEos& eos, const Rheology& rheology, std::size_t first = 0,
                       std::size_t last = static_cast<std::size_t>(-1)) {
  before_gradient_pass(P);
  Records<GradientPass<D, Rheology>::kRecordWidth> records;
  GradientPass<D, Rheology>::pack(P, records);
  GradientPass<D, Rheology> pass{P, eos, rheology, kernel.W(0.0), records.data()};
  pair_loop<D>(P.x, nl, kernel, first, std::min(last, P.n_material), pass);
}

// Pass 2 (ForcePass) over the material particles [first, last) of the list.
template <int D>
void run_force_pass(Particles<D>& P, const NeighbourList& nl, const WendlandC2<D>& kernel,
                    const ForceParameters& k, const Vec<D>& gravity, std::size_t first = 0,
                    std::size_t last = static_cast<std::size_t>(-1)) {
  before_force_pass(P);
  Records<ForcePass<D>::kRecordWidth> records;
  ForcePass<D>::pack(P, nullptr, records);
  ForcePass<D> pass{P, k, gravity, records.data()};
  pair_loop<D>(P.x, nl, kernel, first, std::min(last, P.n_material), pass);
}

// Pass 2 on the listed particles only (runs of nearby indices share one list and one pass):
// keeps the 3D lattice tests fast in Debug builds.
template <int D>
void run_force_pass_at(Particles<D>& P, const WendlandC2<D>& kernel, const ForceParameters& k,
                       const Vec<D>& gravity, std::vector<std::size_t> which) {
  std::sort(which.begin(), which.end());
  for (std::size_t a = 0; a < which.size();) {
    std::size_t b = a + 1;
    while (b < which.size() && which[b] - which[b - 1] <= 16) ++b;
    const std::size_t first = which[a], last = which[b - 1] + 1;
    const NeighbourList nl = neighbours_of(P, kernel.support(), first, last);
    run_force_pass<D>(P, nl, kernel, k, gravity, first, last);
    a = b;
  }
}

// The paper's parameters on a lattice of spacing dx: h = 1.75 dx, c = 35 m/s, rho0 = 1680.
template <int D>
ForceParameters force_parameters_d(double dx, double alpha, double delta) {
  const double h = 1.75 * dx;
  const WendlandC2<D> kernel(h);
  return ForceParameters{h, 35.0, 1680.0, alpha, delta, kernel.W(dx)};
}

}  // namespace sph::test
