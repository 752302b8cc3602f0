#pragma once
// Energies: kinetic and potential energy (above the datum) at every sample, the energy
// dissipated so far (Eq. 38, with the initial kinetic energy included for scenes that start
// moving and without what the particles that left through an open end carried out), and the
// fastest particle's speed.
#include <algorithm>

#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class EnergyProbe final : public Probe {
 public:
  explicit EnergyProbe(const RunContext<D, Solver>& run) : run_(run) {}

  double kinetic_peak() const { return ek_peak_; }

  void start() override {
    e0_ = now();
    ek_peak_ = e0_.kinetic;
  }
  void restore(const StateReader& r) override {
    e0_ = {r.number("energy.kinetic_initial_j"), r.number("energy.potential_initial_j")};
    ek_peak_ = r.number("energy.kinetic_peak_j");
    Series& S = run_.series;
    S.kinetic_energy = r.series("kinetic_energy");
    S.potential_energy = r.series("potential_energy");
    S.dissipated_energy = r.series("dissipated_energy");
    S.max_speed = r.series("max_speed");
  }
  void save(StateWriter& w) const override {
    w.put("energy.kinetic_initial_j", e0_.kinetic);
    w.put("energy.potential_initial_j", e0_.potential);
    w.put("energy.kinetic_peak_j", ek_peak_);
  }

  void sample(double) override {
    Series& S = run_.series;
    const Energies<D> e = now();
    S.kinetic_energy.push_back(e.kinetic);
    S.potential_energy.push_back(e.potential);
    S.dissipated_energy.push_back(e0_.kinetic + e0_.potential - e.kinetic - e.potential - removed());
    S.max_speed.push_back(run_.comm.max(max_speed(run_.particles())));
    ek_peak_ = std::max(ek_peak_, e.kinetic);
    run_.write("kinetic_energy", e.kinetic);
    run_.write("potential_energy", e.potential);
    run_.write("dissipated_energy", S.dissipated_energy.back());
    run_.write("max_speed", S.max_speed.back());
  }

  void summarise(Summary& s) override {
    const Series& S = run_.series;
    s.put("energy.potential_initial_j", e0_.potential);
    s.put("energy.kinetic_initial_j", e0_.kinetic);
    s.put("energy.kinetic_peak_j", ek_peak_);
    s.put("energy.kinetic_final_j", S.kinetic_energy.back());
    s.put("energy.dissipated_final_j", S.dissipated_energy.back());
    s.put("energy.removed_j", removed());
    s.put("energy.potential_final_j", S.potential_energy.back());
  }

 private:
  // Over all ranks, for the whole flume.
  Energies<D> now() const {
    const Energies<D> e = energies(run_.particles(), run_.solver.gravity(), run_.datum);
    double v[2] = {e.kinetic, e.potential};
    run_.comm.sum(v);
    return {run_.scale * v[0], run_.scale * v[1]};
  }
  // What the particles removed so far carried out (E_K + E_P above the datum).
  double removed() const {
    double v[2] = {run_.solver.removed_energy(), run_.solver.removed_mass()};
    run_.comm.sum(v);
    return run_.scale * (v[0] + run_.solver.gravity().dot(run_.datum) * v[1]);
  }
  const RunContext<D, Solver>& run_;
  Energies<D> e0_{};
  double ek_peak_ = 0.0;
};

}  // namespace sph
