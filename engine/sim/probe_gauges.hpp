#pragma once
// Depth gauges: at every sample the flow depth normal to the floor under each gauge and the
// mean velocity along the floor there; the front's arrival at the gauge, and in the summary
// the peak depth, the arrival time, the front velocity and the Froude number.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

template <int D, class Solver>
class GaugeProbe final : public Probe {
 public:
  // The front's series (the front probe samples before this one) gives the arrivals.
  explicit GaugeProbe(const RunContext<D, Solver>& run) : run_(run) {
    Series& S = run_.series;
    for (const auto& g : run_.scene.gauges) {
      // The upstream face of the first structure at or past the gauge.
      double face = std::numeric_limits<double>::infinity();
      for (const auto& row : run_.scene.baffles)
        if (row.distance >= g.distance) face = std::min(face, row.distance);
      for (const auto& dam : run_.scene.check_dams)
        if (dam.distance >= g.distance) face = std::min(face, dam.distance);
      gauges_.push_back(Track{g.name, g.distance, face, 0.0, std::nullopt, std::nullopt});
      Vec<D> origin = Vec<D>::Zero();
      origin[0] = g.distance;
      // Where each stands: on a tank's floor, on the slope or on the run-out.
      lines_.push_back(run_.flume ? run_.flume->gauge_line(g.distance)
                                  : GaugeLine<D>{origin, Vec<D>::Unit(0), Vec<D>::Unit(D - 1)});
      S.gauge_names.push_back(g.name);
    }
    S.gauge_depth.resize(gauges_.size());
    S.gauge_front_velocity.resize(gauges_.size());
  }

  void restore(const StateReader& r) override {
    for (std::size_t g = 0; g < gauges_.size(); ++g) {
      Track& G = gauges_[g];
      const std::string at = "gauge." + G.name;
      G.max_depth = r.number(at + ".max_depth_m");
      G.arrival_time = r.optional(at + ".arrival_time_s");
      G.front_velocity = r.optional(at + ".front_velocity_mps");
      run_.series.gauge_depth[g] = r.series("gauges/" + G.name + "/depth");
      run_.series.gauge_front_velocity[g] = r.series("gauges/" + G.name + "/front_velocity");
    }
  }
  void save(StateWriter& w) const override {
    for (const Track& G : gauges_) {
      const std::string at = "gauge." + G.name;
      w.put(at + ".max_depth_m", G.max_depth);
      w.put(at + ".arrival_time_s", G.arrival_time);
      w.put(at + ".front_velocity_mps", G.front_velocity);
    }
  }

  void sample(double t) override {
    const auto& P = run_.particles();
    Series& S = run_.series;
    const double dx = run_.scene.resolution.dx;
    const std::size_t k = S.time.size() - 1;
    const double front = S.front_position[k];
    for (std::size_t g = 0; g < gauges_.size(); ++g) {
      Track& G = gauges_[g];
      const GaugeLine<D>& line = lines_[g];
      const double depth = run_.comm.max(gauge_depth(P, line, dx));
      G.max_depth = std::max(G.max_depth, depth);
      // Mean velocity along the floor of the material at the gauge (0 when dry).
      double vc[2] = {0.0, 0.0};
      for (std::size_t i = 0; i < P.n_material; ++i)
        if (in_continuum(P, i) && line.covers(P.x_n[i], dx)) {
          vc[0] += P.v_n[i].dot(line.along);
          ++vc[1];
        }
      run_.comm.sum(vc);
      S.gauge_depth[g].push_back(depth);
      S.gauge_front_velocity[g].push_back(vc[1] ? vc[0] / vc[1] : 0.0);
      // The arrival: where the front passed the gauge between the last sample and this one.
      if (!G.arrival_time && k > 0 && S.front_position[k - 1] < G.x && front >= G.x) {
        const double t0 = S.time[k - 1], f0 = S.front_position[k - 1];
        const double speed = (front - f0) / (t - t0);
        G.front_velocity = speed;
        G.arrival_time = t0 + (G.x - f0) / speed;
      }
    }
    for (std::size_t g = 0; g < gauges_.size(); ++g) {
      run_.write("gauges/" + gauges_[g].name + "/depth", S.gauge_depth[g].back());
      run_.write("gauges/" + gauges_[g].name + "/front_velocity", S.gauge_front_velocity[g].back());
    }
  }

  void summarise(Summary& s) override {
    const Series& S = run_.series;
    for (std::size_t g = 0; g < gauges_.size(); ++g) {
      Track& G = gauges_[g];
      // The approach speed: the fit of front_speed() within 0.05 s of the arrival, over the
      // samples before the next structure's face entered the front's kernel support (2h),
      // where its walls start to slow the front (else the two-sample speed at the arrival).
      if (G.arrival_time)
        if (const auto v = front_speed(S.time, S.front_position, *G.arrival_time, 0.05,
                                       G.next_face - run_.solver.kernel().support()))
          G.front_velocity = v;
      s.put("gauge." + G.name + ".max_depth_m", G.max_depth);
      // Present only when the front reached the gauge. The Froude number only where no
      // structure stands downstream: before one, the peak depth is the pile-up's.
      if (G.front_velocity) {
        s.put("gauge." + G.name + ".arrival_time_s", *G.arrival_time);
        s.put("gauge." + G.name + ".front_velocity_mps", *G.front_velocity);
        if (G.max_depth > 0.0 && std::isinf(G.next_face))
          s.put("gauge." + G.name + ".froude",
                *G.front_velocity / std::sqrt(-run_.solver.gravity().dot(lines_[g].normal) * G.max_depth));
      }
    }
  }

 private:
  struct Track {
    std::string name;
    double x = 0.0;  // distance from the gate
    double next_face = 0.0;  // distance of the first structure's upstream face at or past x; inf if none
    double max_depth = 0.0;
    std::optional<double> arrival_time, front_velocity;
  };
  const RunContext<D, Solver>& run_;
  std::vector<Track> gauges_;
  std::vector<GaugeLine<D>> lines_;
};

}  // namespace sph
