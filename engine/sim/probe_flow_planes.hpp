#pragma once
// Flow planes: the volume of material past a section of the flume and its rate of change
// between samples. What left through the flume's open end (downstream of every plane) has
// passed them all.
#include <algorithm>
#include <string>
#include <vector>

#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class FlowPlaneProbe final : public Probe {
 public:
  explicit FlowPlaneProbe(const RunContext<D, Solver>& run) : run_(run) {
    for (const auto& fp : run_.scene.flow_planes) planes_.push_back({fp.name, fp.distance});
  }

  void restore(const StateReader& r) override {
    for (Plane& F : planes_) {
      const std::string at = "flow_plane." + F.name;
      F.volume0 = r.number(at + ".volume_initial_m3");
      F.last_volume = r.number(at + ".volume_last_m3");
      F.last_time = r.number(at + ".time_last_s");
      F.peak_rate = r.number(at + ".peak_m3ps");
    }
    for (auto& [path, v] : r.series_under("flow_planes/")) run_.series.named[path] = std::move(v);
  }
  void save(StateWriter& w) const override {
    for (const Plane& F : planes_) {
      const std::string at = "flow_plane." + F.name;
      w.put(at + ".volume_initial_m3", F.volume0);
      w.put(at + ".volume_last_m3", F.last_volume);
      w.put(at + ".time_last_s", F.last_time);
      w.put(at + ".peak_m3ps", F.peak_rate);
    }
  }

  void sample(double t) override {
    const auto& P = run_.particles();
    const double rho0 = run_.params.rho0;
    for (Plane& F : planes_) {
      const double v = run_.scale * run_.comm.sum(volume_past(P, rho0, F.distance,
                                                              [this](const Vec<D>& x) { return run_.along(x); }) +
                                                  run_.solver.removed_mass() / rho0);
      double rate = 0.0;
      if (run_.first_sample()) F.volume0 = v;
      else rate = (v - F.last_volume) / (t - F.last_time);
      F.peak_rate = std::max(F.peak_rate, rate);
      F.last_volume = v;
      F.last_time = t;
      const std::string at = "flow_planes/" + F.name;
      run_.series.named[at + "/rate"].push_back(rate);
      run_.series.named[at + "/volume"].push_back(v - F.volume0);
      run_.write(at + "/rate", rate);
      run_.write(at + "/volume", v - F.volume0);
    }
  }

  void summarise(Summary& s) override {
    for (const Plane& F : planes_) {
      s.put("flow_plane." + F.name + ".peak_m3ps", F.peak_rate);
      s.put("flow_plane." + F.name + ".volume_m3", F.last_volume - F.volume0);
    }
  }

 private:
  struct Plane {
    std::string name;
    double distance = 0.0;
    double volume0 = 0.0, last_volume = 0.0, last_time = 0.0, peak_rate = 0.0;
  };
  const RunContext<D, Solver>& run_;
  std::vector<Plane> planes_;
};

}  // namespace sph
