#pragma once
// A particle set with one field more than Particles<D>, added the way a new field is added to
// Particles::for_each_field: the reordering, the migration and the checkpoint carry it
// without being told (tests/unit/test_fields.cpp, tests/mpi/test_decomposition.cpp).
#include <vector>

#include "core/particles.hpp"

namespace sph::testing {

template <int D>
struct TaggedParticles : Particles<D> {
  std::vector<double> tag;  // integrator state, saved in the checkpoint

  template <class Self, class F>
  static void for_each_field(Self& P, F&& f) {
    Particles<D>::for_each_field(P, f);
    f(FieldInfo{"tag", FieldKind::integrator, true}, P.tag);
  }
};

// The value each particle's tag holds: a function of its id alone.
inline double tag_of(std::int64_t id) { return 0.5 + 3.0 * static_cast<double>(id); }

}  // namespace sph::testing
