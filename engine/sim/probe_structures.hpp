#pragma once
// Structure loads: the pressure lattice on each piece's upstream face (integrated over the
// face) and the momentum exchange with its virtual particles and its contact, both along x
// (downslope), per structure of the whole flume and per baffle row.
//
// The loads ring on time scales of milliseconds and less (2h/c, the sound's, is 1 ms at 10 mm),
// so a sample is the load averaged over the output interval before it: measured every
// run.load_interval and at the sample itself (0: at the sample alone). A load taken at one step
// would catch the ringing at random.
#include <algorithm>
#include <string>
#include <vector>

#include "probes/probes.hpp"
#include "sim/probe.hpp"

namespace sph {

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
    for (const auto& st : L.structures) tracks_.push_back({st.name});
    for (const auto& row : L.rows) tracks_.push_back({row.name});
    // All lattices' points, piece after piece: one interpolation per measurement.
    for (const auto& piece : L.pieces) points_.insert(points_.end(), piece.lattice.begin(), piece.lattice.end());
    pressure_sum_.assign(points_.size(), 0.0);
    force_sum_.assign(L.pieces.size(), 0.0);
    // Measured every this many steps (by the step count: a restart keeps the schedule).
    const double dt = run_.solver.dt();
    load_steps_ = run_.scene.run.load_interval > 0
                      ? std::max<std::int64_t>(1, std::llround(run_.scene.run.load_interval / dt)) : 0;
  }

  void restore(const StateReader& r) override {
    for (Track& T : tracks_) {
      const std::string at = "structure." + T.name;
      T.peak_force = r.number(at + ".peak_force_n");
      T.peak_force_boundary = r.number(at + ".peak_force_boundary_n");
      T.peak_time = r.number(at + ".peak_force_time_s");
      T.peak_pressure = r.number(at + ".peak_pressure_pa");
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
    }
    // The sums of this output interval's measurements so far.
    w.put("loads.measurements", measurements_);
    w.put_array("loads.pressure_sum_pa", pressure_sum_);
    w.put_array("loads.force_boundary_sum_n", force_sum_);
  }

  bool measures_at(std::int64_t step) const override { return load_steps_ && step % load_steps_ == 0; }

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
  }

  // The sample at t: this interval's mean loads (the lattice force is linear in the pressures:
  // the sample integrates their means) into the series and the peaks.
  void sample(double t) override {
    const auto& L = *run_.flume;
    measure();
    const std::size_t n_pieces = L.pieces.size();
    const double n = measurements_;
    std::vector<double> force(n_pieces), force_b(n_pieces), p_peak(n_pieces);
    std::vector<std::vector<double>> pressure(n_pieces);
    for (std::size_t q = 0, at = 0; q < n_pieces; ++q) {
      const auto& piece = L.pieces[q];
      for (std::size_t k = 0; k < piece.lattice.size(); ++k, ++at) {
        pressure[q].push_back(pressure_sum_[at] / n);
        force[q] += pressure[q].back() * piece.point_area[k];
        p_peak[q] = std::max(p_peak[q], pressure[q].back());
      }
      force_b[q] = force_sum_[q] / n;
    }
    measurements_ = 0.0;
    std::fill(pressure_sum_.begin(), pressure_sum_.end(), 0.0);
    std::fill(force_sum_.begin(), force_sum_.end(), 0.0);
    const std::size_t ns = L.structures.size();
    for (std::size_t k = 0; k < ns; ++k) {
      const auto& st = L.structures[k];
      record(tracks_[k], t, st.scale * force[st.piece], st.scale * force_b[st.piece], p_peak[st.piece],
             &pressure[st.piece], &L.pieces[st.piece]);
    }
    for (std::size_t r = 0; r < L.rows.size(); ++r) {
      double f = 0.0, fb = 0.0, pk = 0.0;
      for (const std::size_t k : L.rows[r].structures) {
        const auto& st = L.structures[k];
        f += st.scale * force[st.piece];
        fb += st.scale * force_b[st.piece];
        pk = std::max(pk, p_peak[st.piece]);
      }
      record(tracks_[ns + r], t, f, fb, pk, nullptr, nullptr);
    }
  }

  void summarise(Summary& s) override {
    for (const Track& T : tracks_) {
      s.put("structure." + T.name + ".peak_force_n", T.peak_force);
      s.put("structure." + T.name + ".peak_force_boundary_n", T.peak_force_boundary);
      s.put("structure." + T.name + ".peak_force_time_s", T.peak_time);
      s.put("structure." + T.name + ".peak_pressure_pa", T.peak_pressure);
    }
  }

 private:
  // A structure's (or a row's) peaks over the run.
  struct Track {
    std::string name;
    double peak_force = 0.0, peak_force_boundary = 0.0, peak_time = 0.0, peak_pressure = 0.0;
  };

  void record(Track& T, double t, double f, double fb, double pk, const std::vector<double>* profile,
              const StructurePiece<D>* piece) {
    if (f > T.peak_force) { T.peak_force = f; T.peak_time = t; }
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
  std::vector<double> pressure_sum_, force_sum_;  // per lattice point, per piece
  std::int64_t load_steps_ = 0;
};

}  // namespace sph
