#pragma once
// The generic [tank] geometry: a box with a floor and side walls of the kinds the scene
// names, filled by [[blocks]] on a square lattice with a hydrostatic initial state.
#include <vector>

#include "core/boundary.hpp"
#include "core/particles.hpp"
#include "core/solver.hpp"
#include "scene/scene.hpp"

namespace sph {

template <int D>
struct Domain {
  Particles<D> particles;
  std::vector<ImageGenerator<D>> images;
  std::vector<DomainPlane<D>> planes;
  std::vector<SolidBox<D>> solids;  // structures material must stay out of
  double period = 0.0;          // periodic length along x, 0 if none
  SolverParameters params;
  Vec<D> gravity;
  Vec<D> datum;                 // E_P datum (Eq. 37)
};

// Maps a scene (x, y, z) triple to the solver's coordinates: (x, z) in 2D.
template <int D>
Vec<D> to_solver(const std::array<double, 3>& a) {
  if constexpr (D == 2) return Vec<D>(a[0], a[2]);
  else return Vec<D>(a[0], a[1], a[2]);
}

SolverParameters solver_parameters(const Scene& scene);

template <int D>
Vec<D> gravity_vector(const GravityConfig& g);

// Throws InputError for geometry that the scene parser cannot judge alone.
template <int D>
Domain<D> build_tank(const Scene& scene);

// The number of virtual-particle layers: enough to cover the kernel support.
int boundary_layers(const Scene& scene);

}  // namespace sph
