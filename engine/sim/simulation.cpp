#include "sim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <omp.h>

#include "core/solver.hpp"
#include "geometry/flume.hpp"
#include "geometry/tank.hpp"
#include "parallel/collectives.hpp"
#include "parallel/decomposition.hpp"
#include "sim/checkpoint.hpp"
#include "sim/probes.hpp"
#include "sim/setup.hpp"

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

// The virtual particles in 3D (x, y, z), as particles.h5 holds the material, each with its
// part of the boundary.
template <int D>
io::BoundaryParticles boundary_output(const Scene& s, const std::optional<FlumeLayout<D>>& flume,
                                      const Particles<D>& P) {
  BoundaryParts parts = boundary_parts<D>(s, flume ? &*flume : nullptr, P);
  io::BoundaryParticles out;
  out.names = std::move(parts.names);
  out.global_rotation_y_deg = s.gravity.angle;
  for (std::size_t w = 0; w < P.n_wall; ++w) {
    const Vec<D>& x = P.x[P.n_material + w];
    out.position.insert(out.position.end(), {x[0], D == 3 ? x[1] : 0.0, x[D - 1]});
    out.structure.push_back(static_cast<std::int32_t>(parts.part[w]));
  }
  return out;
}

// What view.py needs to know of the run: the model, the mirror planes, the frame.
template <int D>
io::ViewSettings view_settings(const Scene& s, const std::optional<FlumeLayout<D>>& flume,
                               const std::vector<std::string>& names) {
  io::ViewSettings v;
  v.scene = s.name;
  v.model = flume ? flume->plan.name() : "tank";
  if (flume && flume->plan.kind == ModelKind::strip) {
    v.strips = flume->plan.strips;
    v.strip_width = flume->plan.width;
  }
  v.rotation_y_deg = s.gravity.angle;
  v.names = names;
  return v;
}

// A schedule of samples, snapshots or checkpoints: each comes at the first step on or after
// each multiple of its interval (never, for an interval of 0).
struct Cadence {
  double interval = 0.0, next = 1e300;
  // Due at t (within 1e-9 dt); then the next one is the first multiple past t.
  bool due(double t, double dt) {
    if (t < next - 1e-9 * dt) return false;
    while (next <= t + 1e-9 * dt) next += interval;
    return true;
  }
  // From t = 0: the first one at `first` (a sample at its interval; the snapshot at 0 is taken
  // before the loop).
  static Cadence every(double interval, double first) { return {interval, interval > 0 ? first : 1e300}; }
  // The next multiple of the interval after t (on a restart whose interval changed).
  static Cadence after(double interval, double t) {
    return {interval, interval > 0 ? (std::floor(t / interval + 1e-9) + 1.0) * interval : 1e300};
  }
};

// What an output interval cost, as one row of timing.csv: the wall time per step and its share
// by stage on rank 0 (the solver's stages, and the probes' own pair loops and reductions), the
// material's list entries per particle over all ranks, the steps per list build, and the
// virtual particles with material in reach (the wall passes' rows) with their entries. Timing is
// not a result: it is kept out of series.h5, whose bits a run must reproduce.
struct CostLog {
  static constexpr const char* header =
      "t_s,step,wall_s,ms_per_step,neighbours_ms,gradients_ms,walls_ms,forces_ms,update_ms,probes_ms,"
      "list_entries_per_particle,steps_per_build,material,walls_in_reach,wall_entries_per_wall";
  std::int64_t step = 0, rebuilds = 0;
  double wall = 0.0, probes = 0.0;
  StageTimes times;

  // The row from the last one to now (collective: the list entries are summed over the ranks).
  template <class Solver>
  std::string row(const Solver& solver, parallel::Communicator& comm, double wall_now, double probes_now) {
    const std::int64_t entries = comm.sum(static_cast<std::int64_t>(solver.neighbour_pairs()));
    const std::int64_t material = comm.sum(static_cast<std::int64_t>(solver.P.n_material));
    const std::int64_t walls = comm.sum(static_cast<std::int64_t>(solver.walls_in_reach()));
    const std::int64_t wall_entries = comm.sum(static_cast<std::int64_t>(solver.wall_pairs()));
    const StageTimes& T = solver.stage_times();
    const double n = static_cast<double>(std::max<std::int64_t>(solver.steps() - step, 1));
    const double builds = static_cast<double>(solver.list_rebuilds() - rebuilds);
    auto ms = [&](double now, double before) { return 1e3 * (now - before) / n; };
    std::string line = fmt::format(
        "{:.6g},{},{:.6g},{:.6g},{:.4g},{:.4g},{:.4g},{:.4g},{:.4g},{:.4g},{:.6g},{:.4g},{},{},{:.4g}", solver.time(),
        solver.steps(), wall_now, ms(wall_now, wall), ms(T.neighbours, times.neighbours),
        ms(T.gradients, times.gradients), ms(T.walls, times.walls), ms(T.forces, times.forces),
        ms(T.update, times.update), ms(probes_now, probes),
        material ? static_cast<double>(entries) / static_cast<double>(material) : 0.0,
        builds > 0 ? n / builds : 0.0, material, walls,
        walls ? static_cast<double>(wall_entries) / static_cast<double>(walls) : 0.0);
    step = solver.steps(); rebuilds = solver.list_rebuilds(); wall = wall_now; probes = probes_now; times = T;
    return line;
  }
};

// timing.csv's rows up to `step0`, the header kept: a restart runs the later steps again. A
// row supersedes the earlier rows of its step and after (those of a launch that ran past its
// last checkpoint before it stopped), so the steps ascend.
void keep_timing_to(const std::string& path, std::int64_t step0) {
  std::ifstream in(path);
  std::string header, line;
  if (!std::getline(in, header)) return;
  std::vector<std::pair<std::int64_t, std::string>> rows;
  while (std::getline(in, line)) {
    const auto comma = line.find(',');
    if (comma == std::string::npos) continue;
    const std::int64_t step = std::strtoll(line.c_str() + comma + 1, nullptr, 10);
    while (!rows.empty() && rows.back().first >= step) rows.pop_back();
    if (step <= step0) rows.emplace_back(step, line);
  }
  in.close();
  std::string kept = header + '\n';
  for (const auto& r : rows) kept += r.second + '\n';
  io::write_text_file(path, kept);
}

// The run folder: log.txt, series.h5 (rank 0) and particles.h5 (all ranks together when there
// are several). A restart continues it: log.txt grows, series.h5 starts from the checkpoint's
// series, particles.h5 keeps its snapshots up to the checkpoint, timing.csv its rows.
struct RunFolder {
  std::ofstream log;
  std::ofstream timing;  // timing.csv: the cost of each output interval (CostLog)
  std::unique_ptr<io::SeriesWriter> series;
  std::unique_ptr<io::SnapshotWriter> snapshots;

  RunFolder(const Scene& s, const RunOptions& o, parallel::Communicator& comm, std::int64_t step0) {
    const bool write = !o.out_dir.empty(), root = comm.rank() == 0;
    if (write && root) {
      std::filesystem::create_directories(o.out_dir);
      io::write_text_file(o.out_dir + "/resolved.toml", to_toml(s));
      log.open(o.out_dir + "/log.txt", o.restart ? std::ios::app : std::ios::trunc);
      if (o.restart) keep_timing_to(o.out_dir + "/timing.csv", step0);
      timing.open(o.out_dir + "/timing.csv", o.restart ? std::ios::app : std::ios::trunc);
      if (timing.tellp() == 0) timing << CostLog::header << '\n' << std::flush;
      series = std::make_unique<io::SeriesWriter>(o.out_dir + "/series.h5",
                                                  o.restart ? o.restart->series : io::SeriesData{});
    }
    if (write && comm.size() > 1)
      snapshots = std::make_unique<io::SnapshotWriter>(o.out_dir, comm.native_handle(), comm.rank(), step0);
    else if (write && root)
      snapshots = std::make_unique<io::SnapshotWriter>(o.out_dir, nullptr, 0, step0);
  }
  void say(const std::string& line) {
    if (log) log << line << '\n' << std::flush;
  }
  // Positions and velocities in 3D (x, y, z) for ParaView. One rank: in id order. More: every
  // rank writes its rows collectively (parallel HDF5).
  template <int D, class Solver>
  void snapshot(const Solver& solver, parallel::Communicator& comm) {
    if (!snapshots) return;
    if (comm.size() == 1) {
      const parallel::SnapshotData g = parallel::gather_snapshot<D>(comm, solver.P, solver.eos());
      snapshots->write(solver.time(), solver.steps(), {g.pos, g.vel, g.rho, g.p, g.gam, g.id});
      return;
    }
    const parallel::SnapshotData l = parallel::local_snapshot<D>(solver.P, solver.eos());
    const auto [offset, total] = parallel::rows_of_rank(comm, l.id.size());
    snapshots->write_collective(solver.time(), solver.steps(), {l.pos, l.vel, l.rho, l.p, l.gam, l.id}, offset,
                                total);
  }
};

// One run: the scene built and distributed over the ranks, the solver, the run folder, the
// probes and the schedules; run() is the time loop.
template <int D, class Rheology>
class Run {
 public:
  using SolverT = Solver<D, Rheology>;

  Run(const Scene& s, const RunOptions& o, Rheology rheology)
      : s_(s), o_(o), wall_start_(Clock::now()), comm_(o.comm ? *o.comm : serial_), built_(build_domain<D>(s)),
        decomposition_(comm_) {
    Domain<D>& dom = built_.domain;
    const auto& flume = built_.flume;
    const io::Checkpoint* restart = o.restart;
    n_material0_ = dom.particles.n_material;
    n_wall_ = dom.particles.n_wall;
    // Every rank builds the scene and keeps its ORB share.
    if (dom.particles.key.size() != dom.particles.n_owned()) dom.particles.assign_keys();
    KeyGroups piece_walls = flume ? structure_walls(*flume, dom.particles) : KeyGroups{};
    // boundary.h5 and view.py: from the whole scene, which every rank holds before it is
    // distributed, by rank 0 on a fresh run (a restart keeps those of its first run).
    std::optional<io::BoundaryParticles> boundary;
    if (!restart && !o.out_dir.empty() && comm_.rank() == 0) boundary = boundary_output(s, flume, dom.particles);
    if (restart) load_material(dom.particles, *restart);
    decomposition_.distribute(dom.particles, /*with_state=*/restart != nullptr);
    // Threads: as asked, or all the cores but for small scenes, where the fork-join cost of the
    // dozen parallel loops per step outweighs the work.
    const std::size_t small_scene = D == 2 ? 4000 : 1500;
    threads_ = o.threads > 0 ? o.threads : n_material0_ < small_scene ? 1 : omp_get_max_threads();
    omp_set_num_threads(threads_);
    const double scale = flume ? flume->extensive_scale : 1.0;
    const Vec<D> datum = dom.datum;
    const SolverParameters params = dom.params;
    solver_ = std::make_unique<SolverT>(make_solver<D>(std::move(dom), rheology));
    solver_->set_partition(&decomposition_);
    SolverT& solver = *solver_;

    std::optional<StateReader> saved;
    if (restart) saved.emplace(*restart);
    const std::int64_t step0 = saved ? static_cast<std::int64_t>(saved->number("solver.step")) : -1;
    n_steps_ = std::lround(std::ceil(s.run.end_time / solver.dt() - 1e-9));
    if (restart && n_steps_ <= step0)  // before anything in the run folder changes
      throw InputError(fmt::format("{}: run.end_time = {}: expected more than the checkpoint's t = {} s", s.name,
                                   s.run.end_time, step0 * solver.dt()));
    folder_ = std::make_unique<RunFolder>(s, o, comm_, step0);
    if (boundary) {
      io::write_boundary(o.out_dir, *boundary);
      io::write_view_script(o.out_dir, view_settings(s, flume, boundary->names));
    }
    say(fmt::format("scene {}: {}D, {} material and {} boundary particles, h = {} m, dt = {} s, "
                    "{} ranks x {} threads", s.name, D, n_material0_, n_wall_, params.h, solver.dt(),
                    comm_.size(), threads_));
    if (flume) say(fmt::format("model {}: {}", flume->plan.name(), flume->plan.reason));
    if (flume) say("domain: " + flume->plan.crop_reason);
    if (restart) {
      // The checkpoint holds the removals of all ranks together: rank 0 carries them on.
      solver.resume(restored_solver_state(*saved, comm_.rank() == 0));
      say(fmt::format("restarted from the checkpoint of step {} (t = {} s)", solver.steps(), solver.time()));
    } else {
      solver.evaluate();
    }
    say_decomposition();

    run_ = std::make_unique<RunContext<D, SolverT>>(RunContext<D, SolverT>{
        s, solver, comm_, flume, scale, datum, params, result_.series, folder_->series.get()});
    rest_ = &register_probes(probes_, *run_, std::move(piece_walls));
    if (!o.out_dir.empty())
      checkpoint_ = std::make_unique<CheckpointWriter>(o.out_dir, s, restart ? solver.steps() : -1);
    if (!restart) {
      probes_.start();
      sample();
      snapshot();
      output_ = Cadence::every(s.run.output_interval, s.run.output_interval);
      snapshots_ = Cadence::every(s.run.snapshot_interval, s.run.snapshot_interval);
      checkpoints_ = Cadence::every(s.run.checkpoint_interval, s.run.checkpoint_interval);
    } else {
      restore(*saved);
    }
    cost_ = {solver.steps(), solver.list_rebuilds(), wall_seconds(), probe_seconds_, solver.stage_times()};
  }

  // The time loop: steps, samples, snapshots and checkpoints on their schedules, until the end
  // time, rest (with run.stop_at_rest), a blow-up or a stop request.
  RunResult run() {
    SolverT& solver = *solver_;
    std::optional<Failure> failure;
    std::string end_reason = "end_time";
    int stop_signal = 0;
    Progress progress{o_.progress && !o_.quiet, o_.terminal, *folder_, solver.steps(), wall_start_};
    while (solver.steps() < n_steps_) {
      // A stop asked for on any rank (a signal: its number) stops every rank between two steps.
      stop_signal = static_cast<int>(comm_.max(o_.stop_request ? static_cast<double>(*o_.stop_request) : 0.0));
      if (stop_signal != 0) break;
      failure = parallel::agree_on_failure(comm_, solver.step());  // every rank stops together
      say_decomposition();
      if (failure) break;
      const std::int64_t k = solver.steps();
      const bool last = k == n_steps_;
      const double t = solver.time(), dt = solver.dt();
      if (output_.due(t, dt) || last) {
        sample();
        if (s_.run.stop_at_rest && rest_->at_rest()) {
          end_reason = "at_rest";
          break;
        }
      } else if (probes_.measures_at(k)) {
        const auto start = Clock::now();
        refresh_lists();
        probes_.measure(k);
        probe_seconds_ += std::chrono::duration<double>(Clock::now() - start).count();
      }
      if (!last && snapshots_.due(t, dt)) snapshot();
      if (!last && checkpoints_.due(t, dt)) checkpoint();
      progress.show(solver.time(), s_.run.end_time, k, n_steps_);
    }
    progress.clear();
    if (stop_signal != 0) checkpoint();
    return finish(failure, stop_signal, end_reason);
  }

 private:
  // The summary: the run's own keys, then the probes' (a finished run only).
  // `stop_signal`: the signal that stopped the run, 0 if none.
  RunResult finish(const std::optional<Failure>& failure, int stop_signal, const std::string& end_reason) {
    SolverT& solver = *solver_;
    const double wall = wall_seconds();
    RunResult& result = result_;
    Summary summary(result.summary);
    summary.put("particles", static_cast<std::int64_t>(n_material0_));
    summary.put("boundary_particles", static_cast<std::int64_t>(n_wall_));
    summary.put("steps", static_cast<std::int64_t>(solver.steps()));
    summary.put("sim_time_s", solver.time());
    summary.put("wall_time_s", wall);
    summary.put("ranks", static_cast<std::int64_t>(comm_.size()));
    summary.put("threads", static_cast<std::int64_t>(threads_));
    summary.put("restarts", static_cast<std::int64_t>(restarts_));
    if (stop_signal != 0) {
      // Stopped on request: where to continue from, and no metrics of an unfinished run.
      const std::string path = o_.out_dir + "/checkpoint.h5";
      result.end_reason = stop_signal == SIGTERM ? "terminated" : "interrupted";
      result.exit_code = 4;
      result.stop_signal = stop_signal;
      result.message = fmt::format("stopped at step {} (t = {:.6g} s); continue with sph run --restart {}",
                                   solver.steps(), solver.time(), path);
      summary.put("end_reason", result.end_reason);
      summary.put("message", result.message);
      if (checkpoint_) summary.put("checkpoint", path);
      say(result.end_reason + ": " + result.message);
    } else if (failure) {
      // A blown-up run reports why and where, and no metrics that could pass for results.
      result.end_reason = "unstable";
      result.message = fmt::format("particle {} at step {} (t = {:.6g} s): {}", failure->particle, failure->step,
                                   solver.time(), failure->cause);
      result.exit_code = 3;
      summary.put("end_reason", std::string("unstable"));
      summary.put("failure.message", result.message);
      summary.put("failure.particle", failure->particle);
      summary.put("failure.step", failure->step);
      say("unstable: " + result.message);
    } else {
      snapshot();
      result.end_reason = end_reason;
      summary.put("end_reason", end_reason);
      probes_.summarise(summary);
      say(fmt::format("finished: {} after {} steps, {:.1f} s wall", end_reason, solver.steps(), wall));
    }
    say(fmt::format("ranks: {}, rebalances: {}, communication {:.1f}% of the wall time on rank 0", comm_.size(),
                    decomposition_.rebalances(), 100.0 * comm_.seconds_communicating() / std::max(wall, 1e-9)));
    if (!o_.out_dir.empty() && comm_.rank() == 0) io::write_summary(o_.out_dir + "/summary.toml", result.summary);
    return std::move(result);
  }

  // Particles removed at an open end leave the lists stale: the probes walk them.
  void refresh_lists() {
    if (comm_.any(solver_->lists_stale())) solver_->refresh_lists();
  }

  void sample() {
    const auto start = Clock::now();
    refresh_lists();
    const double t = solver_->time();
    result_.series.time.push_back(t);
    run_->write("time", t);
    probes_.sample(t);
    if (folder_->series) folder_->series->flush();  // a whole sample on the disk: readable after a kill
    probe_seconds_ += std::chrono::duration<double>(Clock::now() - start).count();
    if (solver_->steps() > cost_.step) {  // the same on every rank: the row's sums are collective
      const std::string row = cost_.row(*solver_, comm_, wall_seconds(), probe_seconds_);
      if (folder_->timing) folder_->timing << row << '\n' << std::flush;
    }
  }

  // The run's wall time so far, with that of the runs before a restart.
  double wall_seconds() const {
    return wall_before_ + std::chrono::duration<double>(Clock::now() - wall_start_).count();
  }

  void snapshot() { folder_->snapshot<D>(*solver_, comm_); }

  void checkpoint() {
    if (!checkpoint_) return;
    auto state = [&](StateWriter& w) {
      w.put("run.next_output_s", output_.next);
      w.put("run.next_snapshot_s", snapshots_.next);
      w.put("run.next_checkpoint_s", checkpoints_.next);
      w.put("run.snapshot_interval_s", s_.run.snapshot_interval);
      w.put("run.checkpoint_interval_s", s_.run.checkpoint_interval);
      w.put("run.wall_time_s", wall_seconds());
      w.put("run.restarts", static_cast<double>(restarts_));
      probes_.save(w);
    };
    const io::SeriesData* series = folder_->series ? &folder_->series->data() : nullptr;
    if (checkpoint_->write(*solver_, comm_, state, series))
      say(fmt::format("step {}: checkpoint written (t = {} s)", solver_->steps(), solver_->time()));
  }

  // A restarted run: the schedules, the run's tallies, the probes and the series so far. A
  // changed interval (--set on a restart) takes effect from the next multiple of it.
  void restore(const StateReader& r) {
    const double t = solver_->time();
    output_ = {s_.run.output_interval, r.number("run.next_output_s")};
    snapshots_ = {s_.run.snapshot_interval, r.number("run.next_snapshot_s")};
    checkpoints_ = {s_.run.checkpoint_interval, r.number("run.next_checkpoint_s")};
    if (s_.run.snapshot_interval != r.number("run.snapshot_interval_s"))
      snapshots_ = Cadence::after(s_.run.snapshot_interval, t);
    if (s_.run.checkpoint_interval != r.number("run.checkpoint_interval_s"))
      checkpoints_ = Cadence::after(s_.run.checkpoint_interval, t);
    wall_before_ = r.number("run.wall_time_s");
    restarts_ = static_cast<int>(r.number("run.restarts")) + 1;
    result_.series.time = r.series("time");
    probes_.restore(r);
  }

  void say(const std::string& line) { folder_->say(line); }
  void say_decomposition() {
    for (const auto& line : decomposition_.take_log()) say(line);
  }

  // Progress: on a terminal a line redrawn twice a second; every 10 s a line into log.txt, and
  // on stderr when it is not a terminal (nohup, a log file, Slurm).
  struct Progress {
    bool on, terminal;  // on: stderr shows progress (not --quiet, rank 0)
    RunFolder& folder;
    std::int64_t first_step;
    Clock::time_point start, shown = Clock::now(), logged = shown;
    void show(double t, double end, std::int64_t k, std::int64_t n_steps) {
      const auto now = Clock::now();
      const bool redraw = on && terminal && now - shown > std::chrono::milliseconds(500);
      const bool log = now - logged >= std::chrono::seconds(10);
      if (!redraw && !log) return;
      const double rate = (k - first_step) / std::chrono::duration<double>(now - start).count();
      const std::string line = fmt::format("t = {:.3f} / {:.3f} s   step {}   {:.0f} steps/s   ETA {}", t, end, k,
                                           rate, format_duration((n_steps - k) / rate));
      if (redraw) {
        shown = now;
        std::fprintf(stderr, "\r  %s   ", line.c_str());
      }
      if (log) {
        logged = now;
        folder.say("progress: " + line);
        if (on && !terminal) std::fprintf(stderr, "sph: %s\n", line.c_str());
      }
      std::fflush(stderr);
    }
    void clear() const {
      if (on && terminal) std::fprintf(stderr, "\r%80s\r", "");
    }
  };

  const Scene& s_;
  const RunOptions& o_;
  const Clock::time_point wall_start_;
  parallel::SerialCommunicator serial_;
  parallel::Communicator& comm_;
  Built<D> built_;
  parallel::Decomposition<D> decomposition_;
  std::size_t n_material0_ = 0, n_wall_ = 0;
  int threads_ = 1;
  std::unique_ptr<SolverT> solver_;
  std::int64_t n_steps_ = 0;
  std::unique_ptr<RunFolder> folder_;
  RunResult result_;
  std::unique_ptr<RunContext<D, SolverT>> run_;
  ProbeList probes_;
  const RestProbe<D, SolverT>* rest_ = nullptr;
  std::unique_ptr<CheckpointWriter> checkpoint_;
  Cadence output_, snapshots_, checkpoints_;
  double wall_before_ = 0.0;  // wall seconds of the runs before a restart
  int restarts_ = 0;
  double probe_seconds_ = 0.0;  // wall seconds in the probes (samples and measurements)
  CostLog cost_;
};

template <int D, class Rheology>
RunResult run_impl(const Scene& s, const RunOptions& o, Rheology rheology) {
  return Run<D, Rheology>(s, o, rheology).run();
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

namespace {
// The slots across the flume narrower than 3 dx in a row of baffles, between two baffles or a
// baffle and a side wall: fewer than 3 particles across, each inside the kernel support of both
// faces at once, so the flow through the slot is hardly resolved.
std::vector<std::string> narrow_slots(const Scene& s) {
  std::vector<std::string> out;
  const double dx = s.resolution.dx, W = s.flume.width;
  const auto slot = [&](std::size_t row, double gap, const std::string& a, const std::string& b) {
    if (gap > 1e-9 * dx && gap < 3 * dx)
      out.push_back(fmt::format("row {}: {:.4g} m ({:.2g} dx) between {} and {}, under 3 dx: fewer than 3 "
                                "particles across, so the flow through it is hardly resolved",
                                row + 1, gap, gap / dx, a, b));
  };
  for (std::size_t r = 0; r < s.baffles.size(); ++r) {
    const BaffleRowConfig& b = s.baffles[r];
    std::vector<double> centres = b.centres;
    std::sort(centres.begin(), centres.end());
    double edge = 0;
    std::string from = "the wall at y = 0";
    for (const double y : centres) {
      const std::string to = fmt::format("the baffle centred at y = {:.4g} m", y);
      slot(r, y - b.width / 2 - edge, from, to);
      edge = y + b.width / 2;
      from = to;
    }
    slot(r, W - edge, from, fmt::format("the wall at y = {:.4g} m", W));
  }
  return out;
}

template <int D>
std::string check_dim(const Scene& s) {
  const Built<D> built = build_domain<D>(s);
  const Domain<D>& d = built.domain;
  const auto& P = d.particles;
  const double steps = std::ceil(s.run.end_time / d.params.dt);
  // Bytes per particle of the solver's arrays (with the pair loop's records: 26 doubles in
  // 2D, 28 in 3D), and a rate measured with make bench.
  const double bytes = (D == 2 ? 628.0 : 1124.0) * (P.n_material + P.n_wall) +
                       4.0 * (D == 2 ? 40 : 190) * (P.n_material + P.n_wall);
  // Material particle-steps per second of flume runs on 2 cores (the bench's 3D column runs
  // faster; a flume strip's walls and images take more of a step).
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
    for (const std::string& slot : narrow_slots(s)) out += fmt::format("slot             {}\n", slot);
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
