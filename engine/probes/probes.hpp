#pragma once
// Measurements on the particle state (Sec. 3-4). Pure functions: no I/O, no MPI.
#include <algorithm>
#include <cmath>

#include "core/particles.hpp"

namespace sph {

// A particle belongs to the continuum when its kernel sum W~ (Eq. 33) is at least this:
// scattered grains do not move the front, the run-out or a gauge.
inline constexpr double continuum_kernel_sum = 0.5;

template <int D>
struct Energies {
  double kinetic = 0.0;
  double potential = 0.0;
};

// Eqs. 36-37: E_K = sum 1/2 m v^2; E_P = sum m |g| z_global, where z_global is the elevation
// along -g above the datum point, of the unwrapped position on a periodic domain (a layer
// on an infinite incline keeps losing potential energy as it slides).
template <int D>
Energies<D> energies(const Particles<D>& P, const Vec<D>& gravity, const Vec<D>& datum) {
  double ek = 0.0, ep = 0.0;
#pragma omp parallel for reduction(+ : ek, ep) schedule(static)
  for (std::size_t i = 0; i < P.n_material; ++i) {
    ek += 0.5 * P.mass[i] * P.v_n[i].squaredNorm();
    ep -= P.mass[i] * gravity.dot(P.x_n[i] - P.unwrap[i] - datum);
  }
  return {ek, ep};
}

template <int D>
double total_mass(const Particles<D>& P) {
  double m = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) m += P.mass[i];
  return m;
}

template <int D>
double max_speed(const Particles<D>& P) {
  double v2 = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) v2 = std::max(v2, P.v_n[i].squaredNorm());
  return std::sqrt(v2);
}

// The front: the largest x of a continuum particle, plus half a spacing (the edge of its
// volume), so that a block filling [0, L] has its front at L.
template <int D>
double front_position(const Particles<D>& P, double dx) {
  double front = -1e300;
  for (std::size_t i = 0; i < P.n_material; ++i)
    if (P.kernel_sum[i] >= continuum_kernel_sum) front = std::max(front, P.x_n[i][0]);
  return front > -1e299 ? front + 0.5 * dx : 0.0;
}

// Flow depth normal to the floor (z = 0) at x = xg: the top of the continuum particles
// within one spacing of the gauge, or 0 when there are none.
template <int D>
double gauge_depth(const Particles<D>& P, double xg, double dx) {
  double top = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    if (P.kernel_sum[i] < continuum_kernel_sum) continue;
    if (std::abs(P.x_n[i][0] - xg) >= dx) continue;
    top = std::max(top, P.x_n[i][D - 1] + 0.5 * dx);
  }
  return top;
}

}  // namespace sph
