#include "sim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>

#include <fmt/format.h>
#include <omp.h>

#include "core/solver.hpp"
#include "geometry/flume.hpp"
#include "geometry/tank.hpp"
#include "parallel/decomposition.hpp"
#include "parallel/collectives.hpp"
#include "sim/setup.hpp"
#include "probes/probes.hpp"

namespace sph {

double RunResult::number(const std::string& key) const {
  for (const auto& e : summary)
    if (e.key == key) {
      if (auto d = std::get_if<double>(&e.value)) return *d;
      if (auto i = std::get_if<std::int64_t>(&e.value)) return static_cast<double>(*i);
    }
  throw std::out_of_range("summary has no numeric key " + key);
}

bool RunResult::has(const std::string& key) const {
  for (const auto& e : summary)
    if (e.key == key) return true;
  return false;
}

namespace {

using Clock = std::chrono::steady_clock;

std::string format_duration(double s) {
  if (!(s >= 0.0) || s > 1e7) return "--:--";
  const long t = std::lround(s);
  if (t >= 3600) return fmt::format("{}:{:02}:{:02}", t / 3600, (t / 60) % 60, t % 60);
  return fmt::format("{}:{:02}", t / 60, t % 60);
}

// Tracks one gauge: depth series, the front's arrival and its speed there.
struct GaugeTrack {
  std::string name;
  double x = 0.0;
  double max_depth = 0.0;
  std::optional<double> arrival_time, front_velocity;
};

// The scene's geometry: a tank, or a flume with its model plan and structures.
template <int D>
struct Built {
  Domain<D> domain;
  std::optional<FlumeLayout<D>> flume;
};

template <int D>
Built<D> build_domain(const Scene& s) {
  if (s.geometry != GeometryKind::flume) return {build_tank<D>(s), std::nullopt};
  FlumeLayout<D> layout;
  Domain<D> d = build_flume<D>(s, layout);
  return {std::move(d), std::move(layout)};
}

// The dimension a scene runs in: a flume's model plan decides.
int run_dimension(const Scene& s) {
  if (s.geometry == GeometryKind::flume) return plan_model(s).kind == ModelKind::plane_strain ? 2 : 3;
  return s.run.dimension;
}

// A structure's (or a row's) peaks over the run.
struct StructureTrack {
  std::string name;
  double peak_force = 0.0, peak_force_boundary = 0.0, peak_time = 0.0, peak_pressure = 0.0;
};

struct FlowPlaneTrack {
  std::string name;
  double distance = 0.0;
  double volume0 = 0.0, last_volume = 0.0, last_time = 0.0, peak_rate = 0.0;
};

// Points as (x, y, z) triples: the scene's coordinates.
template <int D>
std::vector<double> xyz(const std::vector<Vec<D>>& pts) {
  std::vector<double> out;
  for (const auto& p : pts) {
    out.push_back(p[0]);
    out.push_back(D == 3 ? p[1] : 0.0);
    out.push_back(p[D - 1]);
  }
  return out;
}

// --- checkpoint.h5 (README, "Checkpoint and restart")

// The material's integrator state as checkpoint rows; P.x's place is taken by the positions of
// the last list build, which a restart needs to rebuild the same lists.
template <int D, class Solver>
io::Checkpoint checkpoint_rows(const Solver& solver) {
  const auto& P = solver.P;
  const std::size_t n = P.n_material;
  io::Checkpoint c;
  c.id.assign(P.id.begin(), P.id.begin() + n);
  auto vectors = [&](const std::string& name, auto&& at) {
    io::CheckpointField f{name, D, {}};
    f.values.reserve(D * n);
    for (std::size_t i = 0; i < n; ++i)
      for (int a = 0; a < D; ++a) f.values.push_back(at(i)[a]);
    c.fields.push_back(std::move(f));
  };
  auto scalars = [&](const std::string& name, const std::vector<double>& v) {
    c.fields.push_back({name, 1, std::vector<double>(v.begin(), v.begin() + n)});
  };
  vectors("x_n", [&](std::size_t i) { return P.x_n[i]; });
  vectors("v_n", [&](std::size_t i) { return P.v_n[i]; });
  vectors("dv", [&](std::size_t i) { return P.dv[i]; });
  vectors("unwrap", [&](std::size_t i) { return P.unwrap[i]; });
  vectors("x_build", [&](std::size_t i) { return solver.build_position(i); });
  scalars("rho_n", P.rho_n);
  scalars("drho", P.drho);
  scalars("mass", P.mass);
  return c;
}

// The scene's particles with the material replaced by the checkpoint's (all rows): walls and
// their keys as built from the scene, the material's keys from its ids, x at the build
// positions, v and rho at the step-start values (both are overwritten by the next step).
template <int D>
void load_material(Particles<D>& P, const io::Checkpoint& c) {
  if (P.key.size() != P.n_owned()) P.assign_keys();  // wall keys follow the scene's material
  const std::size_t n = c.id.size(), nm = P.n_material, nw = P.n_wall;
  auto field = [&](const std::string& name, std::size_t cols) -> const std::vector<double>& {
    const io::CheckpointField& f = c.field(name);
    if (f.cols != cols)
      throw std::runtime_error(fmt::format("checkpoint: particle field '{}' has {} columns, expected {} "
                                           "(a {}D run)", name, f.cols, cols, D));
    return f.values;
  };
  auto vec = [&](const std::string& name) {
    const std::vector<double>& v = field(name, D);
    std::vector<Vec<D>> out(n);
    for (std::size_t i = 0; i < n; ++i)
      for (int a = 0; a < D; ++a) out[i][a] = v[D * i + a];
    return out;
  };
  // Material rows, then the scene's walls, for every evaluation array.
  auto with_walls = [&](auto material, const auto& all) {
    material.insert(material.end(), all.begin() + nm, all.begin() + nm + nw);
    return material;
  };
  const std::vector<double>& rho = field("rho_n", 1);
  std::vector<std::uint64_t> keys(n);
  for (std::size_t i = 0; i < n; ++i) keys[i] = static_cast<std::uint64_t>(c.id[i]) << 16;
  P.x = with_walls(vec("x_build"), P.x);
  P.v = with_walls(vec("v_n"), P.v);
  P.rho = with_walls(rho, P.rho);
  P.p = with_walls(std::vector<double>(n, 0.0), P.p);
  P.mass = with_walls(field("mass", 1), P.mass);
  P.sigma = with_walls(std::vector<Mat<D>>(n, Mat<D>::Zero()), P.sigma);
  P.grad_rho = with_walls(std::vector<Vec<D>>(n, Vec<D>::Zero()), P.grad_rho);
  P.key = with_walls(keys, P.key);
  P.id = c.id;
  P.n_material = n;
  P.x_n = vec("x_n");
  P.v_n = vec("v_n");
  P.rho_n = rho;
  P.dv = vec("dv");
  P.drho = field("drho", 1);
  P.unwrap = vec("unwrap");
  P.grad_v.assign(n, Mat<D>::Zero());
  P.kernel_sum.assign(n, 0.0);
  P.surface_normal.assign(n, Vec<D>::Zero());
  P.strain_rate.assign(n, 0.0);
  P.shift.assign(n, Vec<D>::Zero());
}

template <int D, class Rheology>
RunResult run_impl(const Scene& s, const RunOptions& o, Rheology rheology) {
  namespace fs = std::filesystem;
  const auto wall_start = Clock::now();
  Built<D> built = build_domain<D>(s);
  Domain<D>& dom = built.domain;
  const std::optional<FlumeLayout<D>> flume = std::move(built.flume);
  // Extensive results (mass, energy, volume) are for the whole flume.
  const double scale = flume ? flume->extensive_scale : 1.0;
  auto along = [&](const Vec<D>& x) { return flume ? flume->distance(x) : x[0]; };
  // --- parallel: every rank builds the scene, keeps its ORB share; probes reduce over ranks.
  parallel::SerialCommunicator serial_comm;
  parallel::Communicator& comm = o.comm ? *o.comm : serial_comm;
  const bool root = comm.rank() == 0;
  const std::size_t n_material0 = dom.particles.n_material, n_wall = dom.particles.n_wall;
  // A structure piece's walls by key: the ORB spreads them over the ranks.
  if (dom.particles.key.size() != dom.particles.n_owned()) dom.particles.assign_keys();
  KeyGroups piece_walls;
  if (flume)
    for (std::size_t q = 0; q < flume->pieces.size(); ++q) {
      const auto& piece = flume->pieces[q];
      if (piece.wall_begin == piece.wall_end) continue;
      const auto& key = dom.particles.key;
      piece_walls.add(key[n_material0 + piece.wall_begin], key[n_material0 + piece.wall_end - 1] + 1, q);
    }
  const io::Checkpoint* restart = o.restart;
  if (restart) load_material<D>(dom.particles, *restart);
  parallel::Decomposition<D> decomposition(comm);
  decomposition.distribute(dom.particles, /*with_state=*/restart != nullptr);
  // --- end parallel
  // Threads: as asked, or all the cores but for small scenes, where the fork-join cost of the
  // dozen parallel loops per step outweighs the work (measured: README, Performance).
  const std::size_t small_scene = D == 2 ? 4000 : 1500;
  const int threads = o.threads > 0 ? o.threads
                      : n_material0 < small_scene ? 1 : omp_get_max_threads();
  omp_set_num_threads(threads);
  const double dx = s.resolution.dx;
  const Vec<D> gravity = dom.gravity, datum = dom.datum;
  const SolverParameters params = dom.params;
  Solver<D, Rheology> solver = make_solver<D>(std::move(dom), rheology);
  solver.set_partition(&decomposition);
  const auto& P = solver.P;
  // Probes over all ranks: sums and maxima of each rank's owned material.
  auto global_energies = [&]() {
    Energies<D> e = energies(P, gravity, datum);
    double v[2] = {e.kinetic, e.potential};
    comm.sum(v);
    return Energies<D>{v[0], v[1]};
  };
  auto global_mass = [&]() { return parallel::exact_sum(comm, P.mass.data(), P.n_material); };
  auto global_front = [&]() {
    const bool any = std::any_of(P.kernel_sum.begin(), P.kernel_sum.begin() + P.n_material,
                                 [](double w) { return w >= continuum_kernel_sum; });
    const double f = comm.max(any ? front_position(P, dx, along) : -1e300);
    return f > -1e299 ? f : 0.0;
  };

  const bool write = !o.out_dir.empty();
  const bool write_root = write && root;  // rank 0 writes the run folder
  std::unique_ptr<io::SeriesWriter> series_out;
  std::unique_ptr<io::SnapshotWriter> snapshots;
  std::ofstream log;
  // A restart continues the run folder: log.txt grows, series.h5 is the checkpoint's series
  // (and what follows), particles.h5 keeps its snapshots up to the checkpoint.
  auto state = [&](const std::string& name, std::size_t n) {
    const std::vector<double>& v = restart->get(name);
    if (v.size() != n)
      throw std::runtime_error(fmt::format("checkpoint: state '{}' has {} values, expected {}", name, v.size(), n));
    return v;
  };
  const std::vector<double> run0 = restart ? state("run", 10) : std::vector<double>(10, 0.0);
  const std::int64_t step0 = restart ? static_cast<std::int64_t>(state("solver", 8)[0]) : -1;
  const double end = s.run.end_time;
  const long n_steps = std::lround(std::ceil(end / solver.dt() - 1e-9));
  if (restart && n_steps <= step0)  // before anything in the run folder changes
    throw InputError(fmt::format("{}: run.end_time = {}: expected more than the checkpoint's t = {} s",
                                 s.name, end, step0 * solver.dt()));
  if (write_root) {
    fs::create_directories(o.out_dir);
    io::write_text_file(o.out_dir + "/resolved.toml", to_toml(s));
    log.open(o.out_dir + "/log.txt", restart ? std::ios::app : std::ios::trunc);
    series_out = std::make_unique<io::SeriesWriter>(o.out_dir + "/series.h5",
                                                    restart ? restart->series : io::SeriesData{});
  }
  if (write && comm.size() > 1)  // particles.h5 is opened by all ranks together
    snapshots = std::make_unique<io::SnapshotWriter>(o.out_dir, comm.native_handle(), comm.rank(), step0);
  else if (write_root)
    snapshots = std::make_unique<io::SnapshotWriter>(o.out_dir, nullptr, 0, step0);
  auto say = [&](const std::string& line) {
    if (log) log << line << '\n' << std::flush;
  };
  say(fmt::format("scene {}: {}D, {} material and {} boundary particles, h = {} m, dt = {} s, "
                  "{} ranks x {} threads", s.name, D, n_material0, n_wall, params.h, solver.dt(),
                  comm.size(), threads));
  if (flume) say(fmt::format("model {}: {}", flume->plan.name(), flume->plan.reason));
  if (flume) say("domain: " + flume->plan.crop_reason);
  auto say_decomposition = [&]() {
    for (const auto& line : decomposition.take_log()) say(line);
  };

  if (restart) {
    // The checkpoint holds the removals of all ranks together: rank 0 carries them on.
    const std::vector<double> v = state("solver", 8);
    const double own = root ? 1.0 : 0.0;
    solver.resume({static_cast<std::int64_t>(v[0]), v[1], static_cast<std::int64_t>(own * v[2]), own * v[3],
                   own * v[4], v[5], static_cast<std::int64_t>(v[6]), v[7] != 0.0});
    say(fmt::format("restarted from the checkpoint of step {} (t = {} s)", solver.steps(), solver.time()));
  } else {
    solver.evaluate();
  }
  say_decomposition();
  // The energy the particles removed so far carried out (E_K + E_P above the datum).
  auto energy_removed = [&]() {
    double v[2] = {solver.removed_energy(), solver.removed_mass()};
    comm.sum(v);
    return scale * (v[0] + gravity.dot(datum) * v[1]);
  };
  auto energies_now = [&]() {
    Energies<D> e = global_energies();
    e.kinetic *= scale;
    e.potential *= scale;
    return e;
  };
  // The initial values: measured, or the checkpoint's (run0 = mass0, E_K(0), E_P(0), E_K peak,
  // front0, next output, snapshot and checkpoint times, wall seconds so far, restarts).
  const double mass0 = restart ? run0[0] : scale * global_mass();
  const Energies<D> e0 = restart ? Energies<D>{run0[1], run0[2]} : energies_now();
  const double energy0 = e0.kinetic + e0.potential;
  double ek_peak = restart ? run0[3] : e0.kinetic;
  std::optional<double> rest_since, time_to_rest;

  RunResult result;
  Series& S = result.series;
  std::vector<GaugeTrack> gauges;
  std::vector<GaugeLine<D>> gauge_lines;  // where each stands: on a tank's floor, the slope or the run-out
  for (const auto& g : s.gauges) {
    gauges.push_back(GaugeTrack{g.name, g.distance, 0.0, std::nullopt, std::nullopt});
    Vec<D> origin = Vec<D>::Zero();
    origin[0] = g.distance;
    gauge_lines.push_back(flume ? flume->gauge_line(g.distance)
                                : GaugeLine<D>{origin, Vec<D>::Unit(0), Vec<D>::Unit(D - 1)});
    S.gauge_names.push_back(g.name);
  }
  S.gauge_depth.resize(gauges.size());
  S.gauge_front_velocity.resize(gauges.size());
  // Structures: one track per structure of the whole flume, then one per baffle row.
  std::vector<StructureTrack> structures;
  if (flume) {
    for (const auto& st : flume->structures) structures.push_back({st.name});
    for (const auto& row : flume->rows) structures.push_back({row.name});
  }
  std::vector<FlowPlaneTrack> planes;
  if (flume)
    for (const auto& fp : s.flow_planes) planes.push_back({fp.name, fp.distance});
  const double front0 = restart ? run0[4] : global_front();

  // Snapshot: positions and velocities in 3D (x, y, z) for ParaView.
  // One rank: in id order. More: every rank writes its rows collectively (parallel HDF5).
  auto snapshot = [&]() {
    if (!snapshots) return;
    if (comm.size() == 1) {
      const parallel::SnapshotData g = parallel::gather_snapshot<D>(comm, P, solver.eos());
      snapshots->write(solver.time(), solver.steps(), {g.pos, g.vel, g.rho, g.p, g.gam});
      return;
    }
    const parallel::SnapshotData l = parallel::local_snapshot<D>(P, solver.eos());
    const auto [offset, total] = parallel::rows_of_rank(comm, l.id.size());
    snapshots->write_collective(solver.time(), solver.steps(), {l.pos, l.vel, l.rho, l.p, l.gam}, l.id,
                                offset, total);
  };

  // Structure loads: the pressure lattice on each piece's upstream face (integrated over the
  // face) and the momentum exchange with its virtual particles, both along x (downslope).
  // They ring on time scales of milliseconds and less (2h/c, the sound's, is 1 ms at 10 mm;
  // c is numerical, 10 v_max), so a sample is the load averaged over the output interval
  // before it: measured every run.load_interval and at the sample itself (0: the load at the
  // sample alone). Samples of the load as it is at one step missed or caught the ringing at
  // random: on the quick baffle scene's strip the 10 ms samples' row-1 peak was 5.97 N, the
  // largest load of the 1 ms steps 9.46 N (README, "The flume": structure loads).
  // All lattices' points, piece after piece: one interpolation (one cell grid of the material)
  // per measurement.
  std::vector<Vec<D>> lattice_points;
  if (flume)
    for (const auto& piece : flume->pieces)
      lattice_points.insert(lattice_points.end(), piece.lattice.begin(), piece.lattice.end());
  const std::size_t n_pieces = flume ? flume->pieces.size() : 0;
  // The sums over this interval's measurements: [0] counts them, then the pressure at each
  // lattice point, then each piece's exchange force (the lattice force is linear in the
  // pressures: the sample integrates their means).
  std::vector<double> loads(1 + lattice_points.size() + n_pieces, 0.0);
  auto measure_structures = [&]() {
    if (!flume) return;
    std::vector<double> force_b(n_pieces);
    // Each rank's sums over its own material, summed over the ranks, then divided.
    std::vector<double> sums = pressure_sums(P, solver.kernel(), lattice_points);
    comm.sum(sums);
    const std::vector<double> all = shepard_pressure(sums, 0.1);
    // The momentum exchange: each rank sums the walls it owns, by piece.
    const std::vector<Vec<D>> fw = solver.wall_forces();
    for (std::size_t k = 0; k < fw.size(); ++k)
      if (const long q = piece_walls.find(P.key[P.n_material + k]); q >= 0) force_b[q] += fw[k][0];
    // And the contact of the structures with this rank's material (one box per piece).
    const std::vector<Vec<D>> fs = solver.solid_forces();
    for (std::size_t q = 0; q < fs.size(); ++q) force_b[q] += fs[q][0];  // solids and pieces: 1:1
    comm.sum(force_b);
    loads[0] += 1.0;
    for (std::size_t k = 0; k < all.size(); ++k) loads[1 + k] += all[k];
    for (std::size_t q = 0; q < n_pieces; ++q) loads[1 + all.size() + q] += force_b[q];
  };
  // The sample at t: this interval's mean loads into the series and the peaks.
  auto sample_structures = [&](double t) {
    if (!flume) return;
    const auto& L = *flume;
    measure_structures();
    const double n = loads[0];
    std::vector<double> force(n_pieces), force_b(n_pieces), p_peak(n_pieces);
    std::vector<std::vector<double>> pressure(n_pieces);
    for (std::size_t q = 0, at = 1; q < n_pieces; ++q) {
      const auto& piece = L.pieces[q];
      for (std::size_t k = 0; k < piece.lattice.size(); ++k, ++at) {
        pressure[q].push_back(loads[at] / n);
        force[q] += pressure[q].back() * piece.point_area[k];
        p_peak[q] = std::max(p_peak[q], pressure[q].back());
      }
      force_b[q] = loads[1 + lattice_points.size() + q] / n;
    }
    std::fill(loads.begin(), loads.end(), 0.0);
    auto record = [&](StructureTrack& T, double f, double fb, double pk, const std::vector<double>* profile,
                      const StructurePiece<D>* piece) {
      if (f > T.peak_force) { T.peak_force = f; T.peak_time = t; }
      T.peak_force_boundary = std::max(T.peak_force_boundary, fb);
      T.peak_pressure = std::max(T.peak_pressure, pk);
      S.named["structures/" + T.name + "/force"].push_back(f);
      S.named["structures/" + T.name + "/force_boundary"].push_back(fb);
      if (!series_out) return;
      series_out->append("structures/" + T.name + "/force", f);
      series_out->append("structures/" + T.name + "/force_boundary", fb);
      if (profile) {
        const std::string path = "structures/" + T.name + "/pressure";
        series_out->append_row(path, *profile);
        if (S.time.size() == 1) {
          series_out->set_attribute(path, "points_xyz_m", xyz<D>(piece->lattice));
          series_out->set_attribute(path, "point_area_m2", piece->point_area);
        }
      }
    };
    const std::size_t ns = L.structures.size();
    for (std::size_t k = 0; k < ns; ++k) {
      const auto& st = L.structures[k];
      record(structures[k], st.scale * force[st.piece], st.scale * force_b[st.piece], p_peak[st.piece],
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
      record(structures[ns + r], f, fb, pk, nullptr, nullptr);
    }
  };

  // Flow planes: the rate is the change of the volume past the section between samples. What
  // left through the flume's open end (downstream of every plane) has passed them all.
  auto sample_planes = [&](double t) {
    for (auto& F : planes) {
      const double v = scale * comm.sum(volume_past(P, params.rho0, F.distance, along) +
                                        solver.removed_mass() / params.rho0);
      double rate = 0.0;
      if (S.time.size() == 1) F.volume0 = v;
      else rate = (v - F.last_volume) / (t - F.last_time);
      F.peak_rate = std::max(F.peak_rate, rate);
      F.last_volume = v;
      F.last_time = t;
      S.named["flow_planes/" + F.name + "/rate"].push_back(rate);
      S.named["flow_planes/" + F.name + "/volume"].push_back(v - F.volume0);
      if (series_out) {
        series_out->append("flow_planes/" + F.name + "/rate", rate);
        series_out->append("flow_planes/" + F.name + "/volume", v - F.volume0);
      }
    }
  };

  auto sample = [&]() {
    // Particles removed this step (open end): the structure probes walk the lists.
    if (comm.any(solver.lists_stale())) solver.refresh_lists();
    const double t = solver.time();
    const Energies<D> e = energies_now();
    const double front = global_front();
    // Conservation across ranks (tests/mpi): every output has the count and the mass.
    const double particle_count = static_cast<double>(comm.sum(static_cast<std::int64_t>(P.n_material)));
    const double mass_now = scale * global_mass();
    S.time.push_back(t);
    S.front_position.push_back(front);
    S.kinetic_energy.push_back(e.kinetic);
    S.potential_energy.push_back(e.potential);
    // Eq. 38, with the initial kinetic energy included for scenes that start moving, and
    // without what the particles that left through an open end carried out.
    S.dissipated_energy.push_back(energy0 - e.kinetic - e.potential - energy_removed());
    S.max_speed.push_back(comm.max(max_speed(P)));
    ek_peak = std::max(ek_peak, e.kinetic);
    const std::size_t k = S.time.size() - 1;
    for (std::size_t g = 0; g < gauges.size(); ++g) {
      GaugeTrack& G = gauges[g];
      const GaugeLine<D>& line = gauge_lines[g];
      const double depth = comm.max(gauge_depth(P, line, dx));
      G.max_depth = std::max(G.max_depth, depth);
      // Mean velocity along the floor of the material at the gauge (0 when dry).
      double vsum = 0.0;
      double cnt = 0;
      for (std::size_t i = 0; i < P.n_material; ++i)
        if (P.kernel_sum[i] >= continuum_kernel_sum && line.covers(P.x_n[i], dx)) {
          vsum += P.v_n[i].dot(line.along);
          ++cnt;
        }
      double vc[2] = {vsum, cnt};
      comm.sum(vc);
      vsum = vc[0];
      cnt = vc[1];
      S.gauge_depth[g].push_back(depth);
      S.gauge_front_velocity[g].push_back(cnt ? vsum / cnt : 0.0);
      if (!G.arrival_time && k > 0 && S.front_position[k - 1] < G.x && front >= G.x) {
        const double t0 = S.time[k - 1], f0 = S.front_position[k - 1];
        const double speed = (front - f0) / (t - t0);
        G.front_velocity = speed;
        G.arrival_time = t0 + (G.x - f0) / speed;
      }
    }
    if (series_out) {
      series_out->append("time", t);
      series_out->append("front_position", front);
      series_out->append("kinetic_energy", e.kinetic);
      series_out->append("potential_energy", e.potential);
      series_out->append("dissipated_energy", S.dissipated_energy.back());
      series_out->append("max_speed", S.max_speed.back());
      series_out->append("particle_count", particle_count);
      series_out->append("total_mass", mass_now);
      for (std::size_t g = 0; g < gauges.size(); ++g) {
        series_out->append("gauges/" + gauges[g].name + "/depth", S.gauge_depth[g].back());
        series_out->append("gauges/" + gauges[g].name + "/front_velocity",
                           S.gauge_front_velocity[g].back());
      }
    }
    sample_structures(t);
    sample_planes(t);
    if (series_out) series_out->flush();  // a whole sample on the disk: readable after a kill
    // Rest: E_K below rest_fraction of its peak for rest_hold seconds.
    if (ek_peak > 0.0 && e.kinetic < s.run.rest_fraction * ek_peak) {
      if (!rest_since) rest_since = t;
    } else {
      rest_since.reset();
    }
    if (rest_since && t - *rest_since >= s.run.rest_hold - 1e-12) time_to_rest = *rest_since;
  };

  // Everything the loop below reads from the steps before, for checkpoint.h5. Samples,
  // snapshots and checkpoints come at the first step on or after each multiple of their interval.
  double next_out = s.run.output_interval, next_snap = 0.0, next_ckpt = 0.0;
  const double wall_before = run0[8];
  const int restarts = static_cast<int>(run0[9]) + (restart ? 1 : 0);
  // Each rank counts what it removed (and how deep anything got into a wall); a checkpoint
  // holds the totals over the ranks, so that a restart on any number of ranks goes on from
  // them (collective).
  auto removed_total = [&](SolverState st) {
    double tally[3] = {static_cast<double>(st.removed), st.removed_mass, st.removed_energy};
    comm.sum(tally);
    st.removed = static_cast<std::int64_t>(tally[0]);
    st.removed_mass = tally[1];
    st.removed_energy = tally[2];
    st.max_penetration = comm.max(st.max_penetration);
    return st;
  };
  // `st` is solver.state() with the tallies of every rank (removed_total()).
  auto probe_state = [&](const SolverState& st) {
    std::map<std::string, std::vector<double>> m;
    m["solver"] = {double(st.step), st.v_max, double(st.removed), st.removed_mass, st.removed_energy,
                   st.max_penetration, double(st.last_sort), st.rebuild ? 1.0 : 0.0};
    const double wall = std::chrono::duration<double>(Clock::now() - wall_start).count();
    m["run"] = {mass0, e0.kinetic, e0.potential, ek_peak, front0, next_out, next_snap, next_ckpt,
                wall_before + wall, double(restarts)};
    m["intervals"] = {s.run.snapshot_interval, s.run.checkpoint_interval};
    auto opt = [](const std::optional<double>& x) { return x ? std::vector<double>{*x} : std::vector<double>{}; };
    m["rest_since"] = opt(rest_since);
    m["time_to_rest"] = opt(time_to_rest);
    for (const GaugeTrack& G : gauges) {
      m["gauge." + G.name] = {G.max_depth};
      m["gauge." + G.name + ".arrival_time"] = opt(G.arrival_time);
      m["gauge." + G.name + ".front_velocity"] = opt(G.front_velocity);
    }
    for (const StructureTrack& T : structures)
      m["structure." + T.name] = {T.peak_force, T.peak_force_boundary, T.peak_time, T.peak_pressure};
    for (const FlowPlaneTrack& F : planes) m["flow_plane." + F.name] = {F.volume0, F.last_volume, F.last_time, F.peak_rate};
    m["loads"] = loads;
    return m;
  };
  auto restore_probes = [&]() {
    auto opt = [&](const std::string& name) {
      const std::vector<double>& v = restart->get(name);
      return v.empty() ? std::nullopt : std::optional<double>(v.at(0));
    };
    next_out = run0[5];
    next_snap = run0[6];
    next_ckpt = run0[7];
    rest_since = opt("rest_since");
    time_to_rest = opt("time_to_rest");
    for (GaugeTrack& G : gauges) {
      G.max_depth = state("gauge." + G.name, 1)[0];
      G.arrival_time = opt("gauge." + G.name + ".arrival_time");
      G.front_velocity = opt("gauge." + G.name + ".front_velocity");
    }
    for (StructureTrack& T : structures) {
      const auto v = state("structure." + T.name, 4);
      T = {T.name, v[0], v[1], v[2], v[3]};
    }
    loads = state("loads", loads.size());
    for (FlowPlaneTrack& F : planes) {
      const auto v = state("flow_plane." + F.name, 4);
      F.volume0 = v[0]; F.last_volume = v[1]; F.last_time = v[2]; F.peak_rate = v[3];
    }
    // The series so far, from the checkpoint's copy of series.h5.
    auto series = [&](const std::string& path) {
      const auto it = restart->series.datasets.find(path);
      if (it == restart->series.datasets.end())
        throw std::runtime_error(fmt::format("checkpoint: no series '{}'", path));
      return it->second.values;
    };
    S.time = series("time");
    S.front_position = series("front_position");
    S.kinetic_energy = series("kinetic_energy");
    S.potential_energy = series("potential_energy");
    S.dissipated_energy = series("dissipated_energy");
    S.max_speed = series("max_speed");
    for (std::size_t g = 0; g < gauges.size(); ++g) {
      S.gauge_depth[g] = series("gauges/" + gauges[g].name + "/depth");
      S.gauge_front_velocity[g] = series("gauges/" + gauges[g].name + "/front_velocity");
    }
    for (const auto& [path, d] : restart->series.datasets)
      if (d.cols == 0 && (path.starts_with("structures/") || path.starts_with("flow_planes/")))
        S.named[path] = d.values;
  };
  // checkpoint.h5: every rank writes its rows (parallel HDF5), then rank 0 adds the probe
  // state and the series and moves the file into place (atomically: a kill while writing
  // leaves the previous checkpoint).
  const std::string checkpoint_path = o.out_dir + "/checkpoint.h5";
  std::int64_t last_checkpoint = restart ? solver.steps() : -1;
  auto checkpoint = [&]() {
    if (!write || last_checkpoint == solver.steps()) return;
    io::Checkpoint c = checkpoint_rows<D>(solver);
    const SolverState st = removed_total(solver.state());
    const auto [offset, total] = parallel::rows_of_rank(comm, c.id.size());
    const std::string tmp = checkpoint_path + ".tmp";
    io::write_checkpoint_rows(tmp, c, offset, total, comm.size() > 1 ? comm.native_handle() : nullptr);
    comm.any(false);  // a barrier: every rank's rows are in the file
    if (root) {
      c.scene = to_toml(s);
      c.scene_name = s.name;
      c.state = probe_state(st);
      c.series = series_out->data();
      io::write_checkpoint_state(tmp, c);
      io::replace_file(tmp, checkpoint_path);
    }
    last_checkpoint = solver.steps();
    say(fmt::format("step {}: checkpoint written (t = {} s)", solver.steps(), solver.time()));
  };

  if (!restart) {
    sample();
    snapshot();
    next_snap = s.run.snapshot_interval > 0 ? s.run.snapshot_interval : 1e300;
    next_ckpt = s.run.checkpoint_interval > 0 ? s.run.checkpoint_interval : 1e300;
  } else {
    restore_probes();
    // A changed interval (--set on a restart) takes effect from the next multiple of it.
    auto next_multiple = [&](double interval) {
      return interval > 0 ? (std::floor(solver.time() / interval + 1e-9) + 1.0) * interval : 1e300;
    };
    const std::vector<double> was = state("intervals", 2);
    if (s.run.snapshot_interval != was[0]) next_snap = next_multiple(s.run.snapshot_interval);
    if (s.run.checkpoint_interval != was[1]) next_ckpt = next_multiple(s.run.checkpoint_interval);
  }
  std::optional<Failure> failure;
  std::string end_reason = "end_time";
  bool terminated = false;
  int stop_signal = 0;
  auto last_progress = Clock::now(), last_logged = last_progress;
  const bool redraw = o.progress && !o.quiet && o.terminal;
  const std::int64_t first_step = solver.steps();
  // Structure loads measured every this many steps for the means of the samples (by the step
  // count: a restart keeps the schedule); 0: at the output samples only.
  const std::int64_t load_steps =
      flume && s.run.load_interval > 0 ? std::max<std::int64_t>(1, std::llround(s.run.load_interval / solver.dt())) : 0;
  while (solver.steps() < n_steps) {
    // A stop asked for on any rank (a signal) stops every rank between two steps.
    if (const double sig = comm.max(o.stop_request ? static_cast<double>(*o.stop_request) : 0.0); sig > 0) {
      stop_signal = static_cast<int>(sig);
      terminated = true;
      break;
    }
    failure = solver.step();
    failure = parallel::agree_on_failure(comm, failure);  // every rank stops together
    say_decomposition();
    if (failure) break;
    const long k = solver.steps();
    const bool last = k == n_steps;
    const double t = solver.time();
    if (t >= next_out - 1e-9 * solver.dt() || last) {
      while (next_out <= t + 1e-9 * solver.dt()) next_out += s.run.output_interval;
      sample();
      if (s.run.stop_at_rest && time_to_rest) { end_reason = "at_rest"; break; }
    } else if (load_steps && k % load_steps == 0) {
      if (comm.any(solver.lists_stale())) solver.refresh_lists();
      measure_structures();
    }
    if (t >= next_snap - 1e-9 * solver.dt() && !last) {
      while (next_snap <= t + 1e-9 * solver.dt()) next_snap += s.run.snapshot_interval;
      snapshot();
    }
    if (t >= next_ckpt - 1e-9 * solver.dt() && !last) {
      while (next_ckpt <= t + 1e-9 * solver.dt()) next_ckpt += s.run.checkpoint_interval;
      checkpoint();
    }
    // Progress: redrawn twice a second on a terminal; a line every 10 s into log.txt, and on
    // stderr when it is not a terminal.
    const auto now = Clock::now();
    const bool to_log = now - last_logged >= std::chrono::seconds(10);
    if (to_log || (redraw && now - last_progress > std::chrono::milliseconds(500))) {
      last_progress = now;
      const double elapsed = std::chrono::duration<double>(now - wall_start).count();
      const double rate = (k - first_step) / elapsed;
      const std::string line = fmt::format("t = {:.3f} / {:.3f} s   step {}   {:.0f} steps/s   ETA {}", solver.time(),
                                           end, k, rate, format_duration((n_steps - k) / rate));
      if (redraw) std::fprintf(stderr, "\r  %s   ", line.c_str());
      if (to_log) {
        last_logged = now;
        say("progress: " + line);
        if (o.progress && !o.quiet && !o.terminal) std::fprintf(stderr, "sph: %s\n", line.c_str());
      }
      std::fflush(stderr);
    }
  }
  if (redraw) std::fprintf(stderr, "\r%80s\r", "");
  if (terminated) checkpoint();
  const double wall = wall_before + std::chrono::duration<double>(Clock::now() - wall_start).count();

  auto& out = result.summary;
  auto put = [&](std::string key, io::SummaryValue v) { out.push_back({std::move(key), std::move(v)}); };
  put("particles", static_cast<std::int64_t>(n_material0));
  put("boundary_particles", static_cast<std::int64_t>(n_wall));
  put("steps", static_cast<std::int64_t>(solver.steps()));
  put("sim_time_s", solver.time());
  put("wall_time_s", wall);
  put("ranks", static_cast<std::int64_t>(comm.size()));
  put("threads", static_cast<std::int64_t>(threads));
  put("restarts", static_cast<std::int64_t>(restarts));
  if (terminated) {
    // Stopped on request: where to continue from, and no metrics of an unfinished run.
    result.end_reason = stop_signal == SIGTERM ? "terminated" : "interrupted";
    result.exit_code = 4;
    result.stop_signal = stop_signal;
    result.message = fmt::format("stopped at step {} (t = {:.6g} s); continue with sph run --restart {}",
                                 solver.steps(), solver.time(), checkpoint_path);
    put("end_reason", result.end_reason);
    put("message", result.message);
    if (write) put("checkpoint", checkpoint_path);
    say(result.end_reason + ": " + result.message);
  } else if (failure) {
    // A blown-up run reports why and where, and no metrics that could pass for results.
    result.end_reason = "unstable";
    result.message = fmt::format("particle {} at step {} (t = {:.6g} s): {}", failure->particle,
                                 failure->step, solver.time(), failure->cause);
    result.exit_code = 3;
    put("end_reason", std::string("unstable"));
    put("failure.message", result.message);
    put("failure.particle", failure->particle);
    put("failure.step", failure->step);
    say("unstable: " + result.message);
  } else {
    snapshot();
    result.end_reason = end_reason;
    put("end_reason", end_reason);
    put("mass_initial_kg", mass0);
    put("mass_final_kg", scale * global_mass());
    const std::int64_t removed = comm.sum(solver.removed());
    put("particles_removed", removed);
    put("mass_removed_kg", scale * comm.sum(solver.removed_mass()));
    put("max_wall_penetration_m", comm.max(solver.max_penetration()));
    // A flume: the front's distance past the toe (0 when it stops on the slope). A tank: how
    // far the front moved past where it started. A cropped flume whose flow reached the crop
    // has no front to report, and the summary leaves both keys out (README, "Cropping").
    const double front_end = S.front_position.back();
    const bool past_crop = flume && flume->plan.cropped &&
                           (removed > 0 ||
                            front_end > flume->plan.domain_end - 0.5 * crop_margin(s));
    if (!past_crop) {
      put("front_position_m", front_end);
      put("runout_m", flume ? std::max(0.0, front_end - flume->toe) : std::max(0.0, front_end - front0));
    }
    for (std::size_t g = 0; g < gauges.size(); ++g) {
      GaugeTrack& G = gauges[g];
      // The front velocity at the gauge: the slope of a least-squares line through the front
      // positions within 0.05 s of the arrival, so that a clump joining the front between
      // two samples does not pass for speed (the difference quotient read 9.8 m/s once).
      if (G.arrival_time) {
        double n = 0, st = 0, sf = 0, stt = 0, stf = 0;
        for (std::size_t k = 0; k < S.time.size(); ++k)
          if (std::abs(S.time[k] - *G.arrival_time) <= 0.05 + 1e-12) {
            const double t = S.time[k] - *G.arrival_time, f = S.front_position[k];
            n += 1; st += t; sf += f; stt += t * t; stf += t * f;
          }
        const double den = n * stt - st * st;
        if (n >= 3 && den > 0) G.front_velocity = (n * stf - st * sf) / den;
      }
      put("gauge." + G.name + ".max_depth_m", G.max_depth);
      // Present only when the front reached the gauge.
      if (G.front_velocity) {
        put("gauge." + G.name + ".arrival_time_s", *G.arrival_time);
        put("gauge." + G.name + ".front_velocity_mps", *G.front_velocity);
        if (G.max_depth > 0.0)
          put("gauge." + G.name + ".froude",
              *G.front_velocity / std::sqrt(-gravity.dot(gauge_lines[g].normal) * G.max_depth));
      }
    }
    put("model.kind", flume ? flume->plan.name() : std::string(D == 2 ? "2d" : "full"));
    put("model.width_fraction", flume ? flume->plan.width_fraction : 1.0);
    if (flume) {
      put("model.cropped", flume->plan.cropped);
      put("model.domain_end_m", flume->plan.domain_end);
    }
    for (const StructureTrack& T : structures) {
      put("structure." + T.name + ".peak_force_n", T.peak_force);
      put("structure." + T.name + ".peak_force_boundary_n", T.peak_force_boundary);
      put("structure." + T.name + ".peak_force_time_s", T.peak_time);
      put("structure." + T.name + ".peak_pressure_pa", T.peak_pressure);
    }
    for (const FlowPlaneTrack& F : planes) {
      put("flow_plane." + F.name + ".peak_m3ps", F.peak_rate);
      put("flow_plane." + F.name + ".volume_m3", F.last_volume - F.volume0);
    }
    put("energy.potential_initial_j", e0.potential);
    put("energy.kinetic_initial_j", e0.kinetic);
    put("energy.kinetic_peak_j", ek_peak);
    put("energy.kinetic_final_j", S.kinetic_energy.back());
    put("energy.dissipated_final_j", S.dissipated_energy.back());
    put("energy.removed_j", energy_removed());
    put("energy.potential_final_j", S.potential_energy.back());
    if (time_to_rest) put("time_to_rest_s", *time_to_rest);
    say(fmt::format("finished: {} after {} steps, {:.1f} s wall", end_reason, solver.steps(), wall));
  }
  say(fmt::format("ranks: {}, rebalances: {}, communication {:.1f}% of the wall time on rank 0",
                  comm.size(), decomposition.rebalances(),
                  100.0 * comm.seconds_communicating() / std::max(wall, 1e-9)));
  if (write_root) io::write_summary(o.out_dir + "/summary.toml", out);
  return result;
}

template <int D>
RunResult run_dim(const Scene& s, const RunOptions& o) {
  if (s.material.model == MaterialModel::newtonian)
    return run_impl<D>(s, o, Newtonian{s.material.viscosity});
  return run_impl<D>(s, o, granular_rheology(s));
}

}  // namespace

RunResult run_scene(const Scene& scene, const RunOptions& options) {
  return run_dimension(scene) == 2 ? run_dim<2>(scene, options) : run_dim<3>(scene, options);
}

Scene restart_scene(const io::Checkpoint& checkpoint, const std::vector<std::string>& overrides,
                    const std::string& source) {
  const Scene was = parse_scene(checkpoint.scene, {}, source);
  Scene s = parse_scene(checkpoint.scene, overrides, source);
  s.name = checkpoint.scene_name;
  Scene same = s;
  same.name = was.name;
  same.run.end_time = was.run.end_time;
  same.run.checkpoint_interval = was.run.checkpoint_interval;
  same.run.snapshot_interval = was.run.snapshot_interval;
  if (!(same == was)) {
    std::string sets;
    for (const auto& o : overrides) sets += (sets.empty() ? "" : " ") + o;
    throw InputError(fmt::format("{}: --set {}: expected only run.end_time, run.checkpoint_interval or "
                                 "run.snapshot_interval to change on a restart (the rest is the "
                                 "checkpoint's scene)", source, sets));
  }
  return s;
}

namespace {
template <int D>
std::string check_dim(const Scene& s) {
  const Built<D> built = build_domain<D>(s);
  const Domain<D>& d = built.domain;
  const auto& P = d.particles;
  const double steps = std::ceil(s.run.end_time / d.params.dt);
  // Bytes per particle of the solver's arrays (with the pair loop's records: 26 doubles in
  // 2D, 28 in 3D), and a measured rate (README, Performance).
  const double bytes = (D == 2 ? 628.0 : 1124.0) * (P.n_material + P.n_wall) +
                       4.0 * (D == 2 ? 40 : 190) * (P.n_material + P.n_wall);
  // Material particle-steps per second of flume runs on 2 cores (README, Performance: the
  // bench's 3D column runs at 0.63 M/s, a flume strip's walls and images take more of a step).
  const double rate = D == 2 ? 1.0e6 : 0.35e6;
  const double seconds = P.n_material * steps / rate;
  std::string out;
  out += fmt::format("scene            {}\n", s.name);
  if (built.flume) {
    const ModelPlan& m = built.flume->plan;
    out += fmt::format("model            {} ({}D, width fraction {:.4g}): {}\n", m.name(), D,
                       m.width_fraction, m.reason);
    out += fmt::format("domain           {}\n", m.crop_reason);
    out += fmt::format("structures       {} simulated pieces for {} structures\n",
                       built.flume->pieces.size(), built.flume->structures.size());
  } else {
    out += fmt::format("model            {} ({}D)\n", D == 2 ? "2d" : "full", D);
  }
  out += fmt::format("particles        {} material, {} boundary\n", P.n_material, P.n_wall);
  out += fmt::format("mass             {:.6g} kg{}\n",
                     (built.flume ? built.flume->extensive_scale : 1.0) * total_mass(P),
                     built.flume && D == 2 ? " (the plane-strain slice times the width)" : "");
  out += fmt::format("dx, h            {} m, {} m\n", s.resolution.dx, d.params.h);
  out += fmt::format("dt               {:.6g} s (Eq. 27, c = {} m/s)\n", d.params.dt, d.params.sound_speed);
  out += fmt::format("steps            {:.0f} to t = {} s\n", steps, s.run.end_time);
  out += fmt::format("memory           ~{:.1f} MB\n", bytes / 1e6);
  out += fmt::format("run time         ~{} on 2 cores (at {:.2g} M particle-steps/s){}\n",
                     format_duration(seconds), rate / 1e6,
                     s.run.stop_at_rest ? ", less if the flow comes to rest first" : "");
  return out;
}
}  // namespace

std::string check_scene(const Scene& scene) {
  return run_dimension(scene) == 2 ? check_dim<2>(scene) : check_dim<3>(scene);
}

}  // namespace sph
