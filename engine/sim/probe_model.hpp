#pragma once
// The model the run simulated (summary only): the flume's model plan (plane strain, a strip,
// the full width), the fraction of the width it holds and its crop; a tank is "2d" or "full".
#include <string>

#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class ModelProbe final : public Probe {
 public:
  explicit ModelProbe(const RunContext<D, Solver>& run) : run_(run) {}

  void sample(double) override {}

  void summarise(Summary& s) override {
    const auto& flume = run_.flume;
    s.put("model.kind", flume ? flume->plan.name() : std::string(D == 2 ? "2d" : "full"));
    s.put("model.width_fraction", flume ? flume->plan.width_fraction : 1.0);
    if (flume) {
      s.put("model.cropped", flume->plan.cropped);
      s.put("model.domain_end_m", flume->plan.domain_end);
    }
  }

 private:
  const RunContext<D, Solver>& run_;
};

}  // namespace sph
