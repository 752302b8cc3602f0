#pragma once
// What the time step asks of a domain decomposition (Sec. 2.6, Fig. 3). The core calls these
// hooks a few times per step; the parallel layer (engine/parallel/) implements them over MPI.
// The default is the serial stand-in: one rank owns everything, there is no halo, and every
// reduction returns its argument. No MPI here.
#include <cstddef>

#include "core/particles.hpp"

namespace sph {

// The halo exchanges of a step, in the order of Fig. 3.
enum class HaloStage {
  positions,   // before the neighbour search: x, v, rho, calm (and mass at a build) of halo particles
  first_pass,  // after the first pass: p, stress and renormalised density gradient
  walls,       // after the wall extrapolation: rho, v, p and stress of halo walls
};

template <int D>
class Partition {
 public:
  virtual ~Partition() = default;
  // Global reductions over ranks.
  virtual bool any(bool local) { return local; }
  virtual double max(double local) { return local; }
  // At a list rebuild, before the images are made: owned material and walls move to the rank
  // whose box holds them (and the boxes are rebalanced when the load is uneven).
  virtual void migrate(Particles<D>&, std::size_t /*step*/) {}
  // After the images: appends the halo (particles of other ranks within `reach` of this
  // rank's box, their walls last from P.halo_wall_begin), with the positions stage's fields.
  virtual void build_halo(Particles<D>&, double /*reach*/) {}
  // Refreshes the halo's fields of one stage (the halo's membership is that of the last build).
  virtual void exchange(Particles<D>&, HaloStage) {}
};

}  // namespace sph
