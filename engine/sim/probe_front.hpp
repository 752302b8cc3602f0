#pragma once
// The front: the farthest continuum particle along the flume (x for a tank) at every sample,
// and in the summary its final position and two run-outs past the toe (a tank: past where the
// front started): runout_front_m, the front's, which a few grains that outran the rest move,
// and runout_m, the distance beyond which only run.runout_quantile of the material's volume
// lies, which they do not. runout_volume_m3: the volume past the toe.
#include <algorithm>

#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class FrontProbe final : public Probe {
 public:
  explicit FrontProbe(const RunContext<D, Solver>& run) : run_(run) {}

  void start() override { front0_ = position(); }
  void restore(const StateReader& r) override {
    front0_ = r.number("front.initial_m");
    run_.series.front_position = r.series("front_position");
  }
  void save(StateWriter& w) const override { w.put("front.initial_m", front0_); }

  void sample(double) override {
    const double f = position();
    run_.series.front_position.push_back(f);
    run_.write("front_position", f);
  }

  // A cropped flume whose flow reached the crop has no front to report: both keys are left out.
  void summarise(Summary& s) override {
    const auto& flume = run_.flume;
    const std::int64_t removed = run_.comm.sum(run_.solver.removed());
    const double end = run_.series.front_position.back();
    const bool past_crop = flume && flume->plan.cropped &&
                           (removed > 0 || end > flume->plan.domain_end - 0.5 * crop_margin(run_.scene));
    if (past_crop) return;
    const double origin = flume ? flume->toe : front0_;
    s.put("front_position_m", end);
    s.put("runout_m", std::max(0.0, volume_quantile(run_.scene.run.runout_quantile) - origin));
    s.put("runout_front_m", std::max(0.0, end - origin));
    if (flume)
      s.put("runout_volume_m3",
            run_.scale * run_.comm.sum(volume_past(run_.particles(), run_.params.rho0, origin, along())));
  }

 private:
  // Over the ranks; 0 while no particle is in the continuum.
  double position() const {
    const auto& P = run_.particles();
    bool any = false;
    for (std::size_t i = 0; i < P.n_material && !any; ++i) any = in_continuum(P, i);
    const double f = run_.comm.max(
        any ? front_position(P, run_.scene.resolution.dx, [this](const Vec<D>& x) { return run_.along(x); }) : -1e300);
    return f > -1e299 ? f : 0.0;
  }
  auto along() const {
    return [this](const Vec<D>& x) { return run_.along(x); };
  }
  // The distance along the flume beyond which the fraction q of the material's volume lies
  // (over the ranks: bisection on the volume past a distance, to 0.1 um). The volume past a
  // distance is a step function of it; a step that lands on the target (q N an integer, equal
  // particles) must fall the same way whatever order the ranks sum in, hence the 1e-9.
  double volume_quantile(double q) const {
    const auto& P = run_.particles();
    double lo = 1e300, hi = -1e300;
    for (std::size_t i = 0; i < P.n_material; ++i) {
      lo = std::min(lo, run_.along(P.x_n[i]));
      hi = std::max(hi, run_.along(P.x_n[i]));
    }
    lo = -run_.comm.max(-lo);
    hi = run_.comm.max(hi);
    const double target = q * run_.comm.sum(volume_past(P, 1.0, -1e300, along()));
    for (int k = 0; k < 100 && hi - lo > 1e-7; ++k) {
      const double mid = 0.5 * (lo + hi);
      (run_.comm.sum(volume_past(P, 1.0, mid, along())) > target * (1 + 1e-9) ? lo : hi) = mid;
    }
    return hi;
  }
  const RunContext<D, Solver>& run_;
  double front0_ = 0.0;
};

}  // namespace sph
