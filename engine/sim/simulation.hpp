#pragma once
// The simulation driver: a scene in, a run folder out (summary.toml, series.h5,
// particles.h5/.xdmf, resolved.toml, log.txt, checkpoint.h5). It owns the time loop around
// Solver::step, the probes (sim/probe*.hpp) and the outputs; checkpoints are sim/checkpoint.hpp.
// Exit codes: 0 ok, 2 bad input, 3 unstable, 4 stopped by a signal (SIGTERM, SIGINT, SIGHUP:
// checkpoint.h5 written, docs/user/hpc.md).
#include <csignal>
#include <map>
#include <string>
#include <vector>

#include "io/output.hpp"
#include "parallel/communicator.hpp"
#include "scene/scene.hpp"

namespace sph {

struct RunOptions {
  std::string out_dir;
  int threads = 0;        // 0: OpenMP's default
  bool quiet = false;
  // Progress lines: into log.txt, and on stderr, which is a terminal (one line redrawn twice a
  // second) or not (a line every 10 s: nohup, a log file, Slurm).
  bool progress = false;
  bool terminal = false;
  // The ranks of the run (not owned); null: one process without MPI.
  parallel::Communicator* comm = nullptr;
  // Continues the run of this checkpoint (not owned; the scene is restart_scene()'s).
  const io::Checkpoint* restart = nullptr;
  // Non-zero once a stop was asked for: the number of the signal (SIGTERM, SIGINT, SIGHUP)
  // whose handler set it. The ranks agree, write checkpoint.h5 and stop with end_reason
  // "terminated" (SIGTERM) or "interrupted" (SIGINT, SIGHUP).
  const volatile std::sig_atomic_t* stop_request = nullptr;
};

// Time series sampled at run.output_interval (the contents of series.h5).
struct Series {
  std::vector<double> time, front_position, kinetic_energy, potential_energy, dissipated_energy,
      max_speed;
  std::vector<std::string> gauge_names;
  std::vector<std::vector<double>> gauge_depth, gauge_front_velocity;
  // Structure and flow-plane series by their series.h5 path ("structures/row1.b2/force").
  std::map<std::string, std::vector<double>> named;
};

struct RunResult {
  std::string end_reason;  // "end_time", "at_rest", "unstable", "terminated" or "interrupted"
  std::string message;     // the watchdog's reason when unstable
  int exit_code = 0;
  int stop_signal = 0;  // the signal that stopped the run (exit_code 4), agreed by the ranks
  std::vector<io::SummaryEntry> summary;
  Series series;

  // Convenience for tests: the value of a numeric summary key (throws if missing).
  double number(const std::string& key) const;
  bool has(const std::string& key) const;
};

RunResult run_scene(const Scene& scene, const RunOptions& options);

// The scene of a checkpoint, with `overrides` (--set) applied: only run.end_time,
// run.checkpoint_interval and run.snapshot_interval may change, anything else that differs
// from the checkpoint's scene throws InputError.
Scene restart_scene(const io::Checkpoint& checkpoint, const std::vector<std::string>& overrides,
                    const std::string& source);

// Derived quantities of a scene without running it (sph check).
std::string check_scene(const Scene& scene);

}  // namespace sph
