#pragma once
// The rest detector: the flow is at rest once its kinetic energy has stayed below
// run.rest_fraction of its peak for run.rest_hold seconds; the time to rest is when it fell
// below. With run.stop_at_rest the driver stops there.
#include <optional>

#include "sim/probe.hpp"
#include "sim/probe_energies.hpp"

namespace sph {

template <int D, class Solver>
class RestProbe final : public Probe {
 public:
  // The energy probe samples before this one.
  RestProbe(const RunContext<D, Solver>& run, const EnergyProbe<D, Solver>& energy) : run_(run), energy_(energy) {}

  bool at_rest() const { return time_to_rest_.has_value(); }

  void restore(const StateReader& r) override {
    rest_since_ = r.optional("rest.since_s");
    time_to_rest_ = r.optional("rest.time_to_rest_s");
  }
  void save(StateWriter& w) const override {
    w.put("rest.since_s", rest_since_);
    w.put("rest.time_to_rest_s", time_to_rest_);
  }

  void sample(double t) override {
    const auto& run = run_.scene.run;
    const double peak = energy_.kinetic_peak();
    if (peak > 0.0 && run_.series.kinetic_energy.back() < run.rest_fraction * peak) {
      if (!rest_since_) rest_since_ = t;
    } else {
      rest_since_.reset();
    }
    if (rest_since_ && t - *rest_since_ >= run.rest_hold - 1e-12) time_to_rest_ = *rest_since_;
  }

  void summarise(Summary& s) override {
    if (time_to_rest_) s.put("time_to_rest_s", *time_to_rest_);
  }

 private:
  const RunContext<D, Solver>& run_;
  const EnergyProbe<D, Solver>& energy_;
  std::optional<double> rest_since_, time_to_rest_;
};

}  // namespace sph
