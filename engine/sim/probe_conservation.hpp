#pragma once
// Conservation: the particle count and the total mass at every sample (series.h5 only), and
// in the summary the initial and final mass, what left through open ends, and how deep any
// particle got into a wall.
#include "parallel/collectives.hpp"
#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class ConservationProbe final : public Probe {
 public:
  explicit ConservationProbe(const RunContext<D, Solver>& run) : run_(run) {}

  void start() override { mass0_ = mass(); }
  void restore(const StateReader& r) override { mass0_ = r.number("mass.initial_kg"); }
  void save(StateWriter& w) const override { w.put("mass.initial_kg", mass0_); }

  void sample(double) override {
    const auto& P = run_.particles();
    const double count = static_cast<double>(run_.comm.sum(static_cast<std::int64_t>(P.n_material)));
    const double m = mass();
    run_.write("particle_count", count);
    run_.write("total_mass", m);
  }

  void summarise(Summary& s) override {
    auto& comm = run_.comm;
    s.put("mass_initial_kg", mass0_);
    s.put("mass_final_kg", mass());
    s.put("particles_removed", comm.sum(run_.solver.removed()));
    s.put("mass_removed_kg", run_.scale * comm.sum(run_.solver.removed_mass()));
    s.put("max_wall_penetration_m", comm.max(run_.solver.max_penetration()));
  }

 private:
  // Summed in a fixed order over the ranks: the same bits on any number of them.
  double mass() const {
    const auto& P = run_.particles();
    return run_.scale * parallel::exact_sum(run_.comm, P.mass.data(), P.n_material);
  }
  const RunContext<D, Solver>& run_;
  double mass0_ = 0.0;
};

}  // namespace sph
