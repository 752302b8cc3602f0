#pragma once
// The front: the farthest continuum particle along the flume (x for a tank) at every sample,
// and in the summary its final position and the run-out past the toe (a tank: past where the
// front started).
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
    s.put("front_position_m", end);
    s.put("runout_m", flume ? std::max(0.0, end - flume->toe) : std::max(0.0, end - front0_));
  }

 private:
  // Over the ranks; 0 while no particle is in the continuum.
  double position() const {
    const auto& P = run_.particles();
    const bool any = std::any_of(P.kernel_sum.begin(), P.kernel_sum.begin() + P.n_material,
                                 [](double w) { return w >= continuum_kernel_sum; });
    const double f = run_.comm.max(
        any ? front_position(P, run_.scene.resolution.dx, [this](const Vec<D>& x) { return run_.along(x); }) : -1e300);
    return f > -1e299 ? f : 0.0;
  }
  const RunContext<D, Solver>& run_;
  double front0_ = 0.0;
};

}  // namespace sph
