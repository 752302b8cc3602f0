#pragma once
// Sleep (numerics.sleep): the fraction of the material asleep at every sample, in series.h5
// as asleep_fraction, and in the summary its largest and final values and its mean over the
// samples (the share of the material's pair work the run did not do, to the sampling's
// resolution).
#include <algorithm>
#include <numeric>

#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class SleepProbe final : public Probe {
 public:
  explicit SleepProbe(const RunContext<D, Solver>& run) : run_(run) {}

  void restore(const StateReader& r) override { fraction() = r.series(kPath); }

  void sample(double) override {
    double n[2] = {static_cast<double>(run_.solver.asleep()), static_cast<double>(run_.particles().n_material)};
    run_.comm.sum(n);
    fraction().push_back(n[1] > 0.0 ? n[0] / n[1] : 0.0);
    run_.write(kPath, fraction().back());
  }

  void summarise(Summary& s) override {
    const std::vector<double>& f = fraction();
    s.put("sleep.asleep_fraction_peak", *std::max_element(f.begin(), f.end()));
    s.put("sleep.asleep_fraction_final", f.back());
    s.put("sleep.asleep_fraction_mean", std::accumulate(f.begin(), f.end(), 0.0) / static_cast<double>(f.size()));
  }

 private:
  static constexpr const char* kPath = "asleep_fraction";
  std::vector<double>& fraction() const { return run_.series.named[kPath]; }
  const RunContext<D, Solver>& run_;
};

}  // namespace sph
