#pragma once
// The probes of a run. Each owns its state and its part of the series (in memory and in
// series.h5), of the summary and of the checkpoint; the driver (simulation.cpp) registers them
// in one list and calls them in that order. How to add one: docs/developer/run-driver.md.
//
// Every call but save() is collective: all ranks make it, in the same order, and the probe
// reduces its sums over the ranks itself. Only rank 0 holds a series writer.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "geometry/flume.hpp"
#include "io/output.hpp"
#include "parallel/communicator.hpp"
#include "scene/scene.hpp"
#include "sim/checkpoint.hpp"
#include "sim/simulation.hpp"

namespace sph {

// The summary of a finished run: keys in the order they are put.
class Summary {
 public:
  explicit Summary(std::vector<io::SummaryEntry>& out) : out_(out) {}
  void put(std::string key, io::SummaryValue v) { out_.push_back({std::move(key), std::move(v)}); }

 private:
  std::vector<io::SummaryEntry>& out_;
};

// What the probes of a run read: its scene, solver and ranks, the flume's layout (none for a
// tank), and the series so far.
template <int D, class Solver>
struct RunContext {
  const Scene& scene;
  Solver& solver;  // not const: wall_forces() runs a pair loop
  parallel::Communicator& comm;
  const std::optional<FlumeLayout<D>>& flume;
  double scale;            // extensive results (mass, energy, volume) are for the whole flume
  Vec<D> datum;            // the potential energy is measured above it
  SolverParameters params;
  Series& series;          // the run's result; the driver appends the time before the probes
  io::SeriesWriter* out;   // series.h5, or null (no run folder, or a rank other than 0)

  const Particles<D>& particles() const { return solver.P; }
  // Distance along the flume (x for a tank).
  double along(const Vec<D>& x) const { return flume ? flume->distance(x) : x[0]; }
  bool first_sample() const { return series.time.size() == 1; }
  // A value of a series.h5 dataset (nothing when the run writes no series).
  void write(const std::string& path, double v) const {
    if (out) out->append(path, v);
  }
};

class Probe {
 public:
  virtual ~Probe() = default;
  // A run from t = 0: the initial values, measured once the solver has evaluated its state.
  virtual void start() {}
  // A restarted run instead: the state save() wrote, and the series so far.
  virtual void restore(const StateReader&) {}
  // An output sample at time t.
  virtual void sample(double t) = 0;
  // Steps between samples at which the probe measures (for means over the output interval).
  virtual bool measures_at(std::int64_t /*step*/) const { return false; }
  virtual void measure() {}
  // The summary of a run that finished (at its end time or at rest).
  virtual void summarise(Summary&) {}
  // Its state, under names of its own (on rank 0, which writes the checkpoint; no collectives).
  virtual void save(StateWriter&) const {}
};

// The probes of a run, in the order of their summary keys.
class ProbeList {
 public:
  template <class P, class... Args>
  P& add(Args&&... args) {
    probes_.push_back(std::make_unique<P>(std::forward<Args>(args)...));
    return static_cast<P&>(*probes_.back());
  }
  void start() { for (auto& p : probes_) p->start(); }
  void restore(const StateReader& r) { for (auto& p : probes_) p->restore(r); }
  void sample(double t) { for (auto& p : probes_) p->sample(t); }
  bool measures_at(std::int64_t step) const {
    for (const auto& p : probes_)
      if (p->measures_at(step)) return true;
    return false;
  }
  void measure(std::int64_t step) {
    for (auto& p : probes_)
      if (p->measures_at(step)) p->measure();
  }
  void summarise(Summary& s) { for (auto& p : probes_) p->summarise(s); }
  void save(StateWriter& w) const { for (const auto& p : probes_) p->save(w); }

 private:
  std::vector<std::unique_ptr<Probe>> probes_;
};

}  // namespace sph
