#pragma once
// From a scene to a ready solver: the geometry's particles, images and planes, and the
// rheology the scene names.
#include <cmath>
#include <numbers>

#include "core/solver.hpp"
#include "geometry/tank.hpp"

namespace sph {

inline BinghamMohrCoulomb granular_rheology(const Scene& s) {
  return {std::tan(s.material.friction_angle * std::numbers::pi / 180.0), s.material.cohesion,
          s.material.viscosity, s.numerics.strain_rate_floor};
}

template <int D, class Rheology>
Solver<D, Rheology> make_solver(Domain<D> d, Rheology rheology) {
  Solver<D, Rheology> solver(std::move(d.particles), d.params, rheology, d.gravity);
  for (const auto& g : d.images) solver.add_image_generator(g);
  for (const auto& p : d.planes) solver.add_plane(p);
  for (const auto& b : d.solids) solver.add_solid(b);
  solver.set_period(d.period);
  return solver;
}

}  // namespace sph
