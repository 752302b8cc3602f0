#pragma once
// Structure loads: the pressure lattice on each piece's upstream face (integrated over the
// face), the paper's centre line (10 points up the middle of the face, Sec. 4.3) and the
// momentum exchange with its virtual particles and its contact, all along x (downslope), per
// structure of the whole flume and per baffle row.
//
// The loads ring on time scales of milliseconds and less (2h/c, the sound's, is 1 ms at 10 mm),
// so a sample is the load averaged over the output interval before it: measured every
// run.load_interval and at the sample itself (0: at the sample alone). A load taken at one step
// would catch the ringing at random. Each regular measurement is made at two consecutive steps:
// the leap-frog's odd-even mode flips sign from one step to the next, so measurements an even
// number of steps apart all catch it in one phase, while any mean over whole pairs cancels it
// (docs/validation/load-benchmark.md).
#include <algorithm>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

// The design loads come from the momentum exchange: the pressure lattice misses the deviatoric
// normal stress, which a granular impact carries (docs/validation/load-benchmark.md). Every
// regular load measurement (each run.load_interval, on the step count: the same steps whatever
// the output interval) feeds a trailing mean over run.load_window, whose largest value is the
// impact load; the impulse integrates the same measurements (trapezoids); the static load is
// their mean over the last run.rest_hold of the run. The lattice stays for the pressure profile.
//
// A structure piece's walls by key (the ORB spreads them over the ranks): from the scene's
// particles, before they are distributed.
template <int D>
KeyGroups structure_walls(const FlumeLayout<D>& flume, const Particles<D>& P) {
  KeyGroups groups;
  for (std::size_t q = 0; q < flume.pieces.size(); ++q) {
    const auto& piece = flume.pieces[q];
    if (piece.wall_begin == piece.wall_end) continue;
    groups.add(P.key[P.n_material + piece.wall_begin], P.key[P.n_material + piece.wall_end - 1] + 1, q);
  }
  return groups;
}

template <int D, class Solver>
class StructureProbe final : public Probe {
 public:
  StructureProbe(const RunContext<D, Solver>& run, KeyGroups walls) : run_(run), walls_(std::move(walls)) {
    const auto& L = *run_.flume;
    for (const auto& st : L.structures) tracks_.emplace_back().name = st.name;
    for (const auto& row : L.rows) tracks_.emplace_back().name = row.name;
    // All lattices' points, piece after piece, each followed by its centre line: one
    // interpolation per measurement.
    for (const auto& piece : L.pieces) {
      points_.insert(points_.end(), piece.lattice.begin(), piece.lattice.end());
      points_.insert(points_.end(), piece.centre_line.begin(), piece.centre_line.end());
    }
    pressure_sum_.assign(points_.size(), 0.0);
    force_sum_.assign(L.pieces.size(), 0.0);
    // Measured every this many steps (by the step count: a restart keeps the schedule).
    const auto& cfg = run_.scene.run;
    const double dt = run_.solver.dt();
    load_steps_ = cfg.load_interval > 0 ? std::max<std::int64_t>(1, std::llround(cfg.load_interval / dt)) : 0;
    // The spacing of the regular measurements: the load interval, or the samples' without one.
    const double spacing = load_steps_ ? load_steps_ * dt : cfg.output_interval;
    const std::size_t per = paired() ? 2 : 1;  // measurements per spacing
    window_n_ = per * std::max<std::size_t>(1, std::llround(cfg.load_window / spacing));
    hold_n_ = per * std::max<std::size_t>(1, std::llround(cfg.rest_hold / spacing));
    // Each track's upstream face: the smallest distance along the flume of its lattice points.
    for (const auto& st : L.structures) face_.push_back(face_distance(L.pieces[st.piece]));
    for (const auto& row : L.rows) {
      double f = 1e300;
      for (const std::size_t k : row.structures) f = std::min(f, face_[k]);
      face_.push_back(f);
    }
  }

  void restore(const StateReader& r) override {
    for (Track& T : tracks_) {
      const std::string at = "structure." + T.name;
      T.peak_force = r.number(at + ".peak_force_n");
      T.peak_force_boundary = r.number(at + ".peak_force_boundary_n");
      T.peak_time = r.number(at + ".peak_force_time_s");
      T.peak_pressure = r.number(at + ".peak_pressure_pa");
      T.centre_line = r.number(at + ".centre_line_force_n");
      T.impact = r.number(at + ".impact_force_n");
      T.impact_time = r.number(at + ".impact_time_s");
      T.impulse = r.number(at + ".impulse_ns");
      T.last_time = r.number(at + ".last_load_time_s");
      const std::vector<double>& f = r.checkpoint().get(at + ".recent_force_n");
      const std::vector<double>& t = r.array(at + ".recent_time_s", f.size());
      T.recent_force.assign(f.begin(), f.end());
      T.recent_time.assign(t.begin(), t.end());
    }
    measurements_ = r.number("loads.measurements");
    pressure_sum_ = r.array("loads.pressure_sum_pa", pressure_sum_.size());
    force_sum_ = r.array("loads.force_boundary_sum_n", force_sum_.size());
    for (auto& [path, v] : r.series_under("structures/")) run_.series.named[path] = std::move(v);
  }
  void save(StateWriter& w) const override {
    for (const Track& T : tracks_) {
      const std::string at = "structure." + T.name;
      w.put(at + ".peak_force_n", T.peak_force);
      w.put(at + ".peak_force_boundary_n", T.peak_force_boundary);
      w.put(at + ".peak_force_time_s", T.peak_time);
      w.put(at + ".peak_pressure_pa", T.peak_pressure);
      w.put(at + ".centre_line_force_n", T.centre_line);
      w.put(at + ".impact_force_n", T.impact);
      w.put(at + ".impact_time_s", T.impact_time);
      w.put(at + ".impulse_ns", T.impulse);
      w.put(at + ".last_load_time_s", T.last_time);
      w.put_array(at + ".recent_force_n", {T.recent_force.begin(), T.recent_force.end()});
      w.put_array(at + ".recent_time_s", {T.recent_time.begin(), T.recent_time.end()});
    }
    // The sums of this output interval's measurements so far.
    w.put("loads.measurements", measurements_);
    w.put_array("loads.pressure_sum_pa", pressure_sum_);
    w.put_array("loads.force_boundary_sum_n", force_sum_);
  }

  bool measures_at(std::int64_t step) const override { return regular(step); }

  // One measurement into the interval's sums: each rank's sums over its own material and
  // walls, summed over the ranks.
  void measure() override {
    const auto& P = run_.particles();
    auto& solver = run_.solver;  // wall_forces() runs a pair loop
    std::vector<double> force_b(force_sum_.size());
    std::vector<double> sums = pressure_sums(P, solver.kernel(), points_);
    run_.comm.sum(sums);
    const std::vector<double> pressure = shepard_pressure(sums, 0.1);
    // The momentum exchange: each rank sums the walls it owns, by piece.
    const std::vector<Vec<D>> fw = solver.wall_forces();
    for (std::size_t k = 0; k < fw.size(); ++k)
      if (const long q = walls_.find(P.key[P.n_material + k]); q >= 0) force_b[q] += fw[k][0];
    // And the contact of the structures with this rank's material (one box per piece).
    const std::vector<Vec<D>> fs = solver.solid_forces();
    for (std::size_t q = 0; q < fs.size(); ++q) force_b[q] += fs[q][0];  // solids and pieces: 1:1
    run_.comm.sum(force_b);
    measurements_ += 1.0;
    for (std::size_t k = 0; k < pressure.size(); ++k) pressure_sum_[k] += pressure[k];
    for (std::size_t q = 0; q < force_b.size(); ++q) force_sum_[q] += force_b[q];
    // A regular measurement (not one made only because a sample falls here) feeds the windows.
    const std::int64_t step = solver.steps();
    if (load_steps_ == 0 || regular(step)) window(solver.time(), force_b);
  }

  // The sample at t: this interval's mean loads (the lattice force is linear in the pressures:
  // the sample integrates their means) into the series and the peaks.
  void sample(double t) override {
    const auto& L = *run_.flume;
    measure();
    const std::size_t n_pieces = L.pieces.size();
    const double n = measurements_;
    std::vector<double> force(n_pieces), force_b(n_pieces), p_peak(n_pieces), centre(n_pieces);
    std::vector<std::vector<double>> pressure(n_pieces);
    for (std::size_t q = 0, at = 0; q < n_pieces; ++q) {
      const auto& piece = L.pieces[q];
      for (std::size_t k = 0; k < piece.lattice.size(); ++k, ++at) {
        pressure[q].push_back(pressure_sum_[at] / n);
        force[q] += pressure[q].back() * piece.point_area[k];
        p_peak[q] = std::max(p_peak[q], pressure[q].back());
      }
      for (std::size_t k = 0; k < piece.centre_line.size(); ++k, ++at) centre[q] += pressure_sum_[at] / n * piece.centre_area[k];
      force_b[q] = force_sum_[q] / n;
    }
    measurements_ = 0.0;
    std::fill(pressure_sum_.begin(), pressure_sum_.end(), 0.0);
    std::fill(force_sum_.begin(), force_sum_.end(), 0.0);
    const std::size_t ns = L.structures.size();
    for (std::size_t k = 0; k < ns; ++k) {
      const auto& st = L.structures[k];
      record(tracks_[k], t, st.scale * force[st.piece], st.scale * force_b[st.piece], p_peak[st.piece],
             st.scale * centre[st.piece], &pressure[st.piece], &L.pieces[st.piece]);
    }
    for (std::size_t r = 0; r < L.rows.size(); ++r) {
      double f = 0.0, fb = 0.0, pk = 0.0, c = 0.0;
      for (const std::size_t k : L.rows[r].structures) {
        const auto& st = L.structures[k];
        f += st.scale * force[st.piece];
        fb += st.scale * force_b[st.piece];
        pk = std::max(pk, p_peak[st.piece]);
        c += st.scale * centre[st.piece];
      }
      record(tracks_[ns + r], t, f, fb, pk, c, nullptr, nullptr);
    }
  }

  void summarise(Summary& s) override {
    for (std::size_t k = 0; k < tracks_.size(); ++k) {
      const Track& T = tracks_[k];
      const std::string at = "structure." + T.name;
      // The static load: the mean of the last rest_hold's measurements.
      const std::size_t n = std::min(hold_n_, T.recent_force.size());
      double held = 0.0;
      for (std::size_t j = T.recent_force.size() - n; j < T.recent_force.size(); ++j) held += T.recent_force[j] / n;
      s.put(at + ".peak_force_n", std::max(T.impact, held));
      s.put(at + ".impact_force_n", T.impact);
      s.put(at + ".impact_time_s", T.impact_time);
      if (const auto arrival = arrival_time(face_[k])) s.put(at + ".impact_after_arrival_s", T.impact_time - *arrival);
      s.put(at + ".impulse_ns", T.impulse);
      s.put(at + ".static_force_n", held);
      s.put(at + ".peak_force_boundary_n", T.peak_force_boundary);
      s.put(at + ".lattice_peak_force_n", T.peak_force);
      s.put(at + ".lattice_peak_force_time_s", T.peak_time);
      s.put(at + ".peak_pressure_pa", T.peak_pressure);
      s.put(at + ".centre_line_force_n", T.centre_line);
    }
  }

 private:
  // Regular measurements: at steps k and k + 1 for every k that is a multiple of load_steps_.
  bool paired() const { return load_steps_ > 1; }
  bool regular(std::int64_t step) const {
    return load_steps_ && (step % load_steps_ == 0 || (paired() && step % load_steps_ == 1));
  }

  // A structure's (or a row's) peaks over the run.
  struct Track {
    std::string name;
    double peak_force = 0.0, peak_force_boundary = 0.0, peak_time = 0.0, peak_pressure = 0.0;
    double centre_line = 0.0;  // the largest sample of the centre line's load
    // The exchange load's regular measurements: the largest trailing mean over the window and
    // the middle of that window, the integral so far and the last measurement's time, and the
    // last max(window, hold) measurements.
    double impact = 0.0, impact_time = 0.0, impulse = 0.0, last_time = -1.0;
    std::deque<double> recent_force, recent_time;
  };

  // One regular measurement of the pieces' exchange loads at time t into each track.
  void window(double t, const std::vector<double>& force_b) {
    const auto& L = *run_.flume;
    const std::size_t ns = L.structures.size();
    for (std::size_t k = 0; k < tracks_.size(); ++k) {
      double f = 0.0;
      if (k < ns) f = L.structures[k].scale * force_b[L.structures[k].piece];
      else
        for (const std::size_t j : L.rows[k - ns].structures) f += L.structures[j].scale * force_b[L.structures[j].piece];
      Track& T = tracks_[k];
      if (T.last_time >= 0.0 && !T.recent_force.empty()) T.impulse += 0.5 * (f + T.recent_force.back()) * (t - T.last_time);
      T.last_time = t;
      T.recent_force.push_back(f);
      T.recent_time.push_back(t);
      if (T.recent_force.size() > std::max(window_n_, hold_n_)) {
        T.recent_force.pop_front();
        T.recent_time.pop_front();
      }
      const std::size_t n = std::min(window_n_, T.recent_force.size()), end = T.recent_force.size();
      double mean = 0.0;
      for (std::size_t j = end - n; j < end; ++j) mean += T.recent_force[j] / n;
      if (mean > T.impact) {
        T.impact = mean;
        T.impact_time = 0.5 * (T.recent_time[end - n] + t);
      }
    }
  }

  // When the front (the front probe's series) first came within the kernel's reach 2h of a
  // face at `distance`, where the face's virtual particles first feel the material (the front
  // itself stops short of the face, and passes it only when the material overtops): between
  // two samples by linear interpolation; none if it never did.
  std::optional<double> arrival_time(double face) const {
    const double distance = face - 2.0 * run_.params.h;
    const auto& x = run_.series.front_position;
    const auto& t = run_.series.time;
    for (std::size_t k = 0; k < x.size() && k < t.size(); ++k) {
      if (x[k] < distance) continue;
      if (k == 0) return t[0];
      return t[k - 1] + (distance - x[k - 1]) / (x[k] - x[k - 1]) * (t[k] - t[k - 1]);
    }
    return std::nullopt;
  }

  double face_distance(const StructurePiece<D>& piece) const {
    double f = 1e300;
    for (const auto& p : piece.lattice) f = std::min(f, run_.along(p));
    return f;
  }

  void record(Track& T, double t, double f, double fb, double pk, double centre, const std::vector<double>* profile,
              const StructurePiece<D>* piece) {
    if (f > T.peak_force) { T.peak_force = f; T.peak_time = t; }
    T.centre_line = std::max(T.centre_line, centre);
    T.peak_force_boundary = std::max(T.peak_force_boundary, fb);
    T.peak_pressure = std::max(T.peak_pressure, pk);
    const std::string at = "structures/" + T.name;
    run_.series.named[at + "/force"].push_back(f);
    run_.series.named[at + "/force_boundary"].push_back(fb);
    io::SeriesWriter* out = run_.out;
    if (!out) return;
    out->append(at + "/force", f);
    out->append(at + "/force_boundary", fb);
    if (profile) {
      out->append_row(at + "/pressure", *profile);
      if (run_.first_sample()) {
        out->set_attribute(at + "/pressure", "points_xyz_m", xyz(piece->lattice));
        out->set_attribute(at + "/pressure", "point_area_m2", piece->point_area);
      }
    }
  }
  // Points as (x, y, z) triples: the scene's coordinates.
  static std::vector<double> xyz(const std::vector<Vec<D>>& pts) {
    std::vector<double> out;
    for (const auto& p : pts) {
      out.push_back(p[0]);
      out.push_back(D == 3 ? p[1] : 0.0);
      out.push_back(p[D - 1]);
    }
    return out;
  }

  const RunContext<D, Solver>& run_;
  KeyGroups walls_;
  std::vector<Track> tracks_;
  std::vector<Vec<D>> points_;
  double measurements_ = 0.0;
  std::vector<double> pressure_sum_, force_sum_;  // per lattice and centre-line point, per piece
  std::int64_t load_steps_ = 0;
  std::size_t window_n_ = 1, hold_n_ = 1;  // regular measurements per load window, per rest hold
  std::vector<double> face_;               // per track: its upstream face's distance from the gate
};

}  // namespace sph
