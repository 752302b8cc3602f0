// sph: runs or checks one scene, or prints the reference of the scene keys. Exit codes:
// 0 success, 1 internal error, 2 bad input, 3 unstable run, 4 terminated by SIGTERM
// (checkpoint.h5 written). SIGINT and SIGHUP stop a run as SIGTERM does, then the process ends
// by that signal again, so that the shell sees 130 (129) and a script's loop stops with it.
#include <signal.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <exception>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "parallel/mpi_communicator.hpp"
#include "sph_version.hpp"
#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace {
// Slurm sends SIGTERM before it kills a job, Ctrl-C sends SIGINT and a closed terminal SIGHUP:
// the run loop sees the signal's number, writes a checkpoint and stops (simulation.hpp,
// RunOptions::stop_request).
volatile std::sig_atomic_t stop_requested = 0;
extern "C" void on_stop_signal(int sig) { stop_requested = sig; }

// The files a run writes into its folder: a new run into a folder that holds them replaces
// another run's results, which needs --overwrite.
constexpr const char* run_files[] = {"summary.toml",  "series.h5",         "particles.h5",  "particles.xdmf",
                                     "boundary.h5",   "boundary.xdmf",     "view.py",       "checkpoint.h5",
                                     "checkpoint.h5.tmp", "resolved.toml", "log.txt",       "timing.csv"};

std::vector<std::string> run_files_in(const std::string& dir) {
  std::vector<std::string> found;
  for (const char* f : run_files)
    if (std::filesystem::exists(std::filesystem::path(dir) / f)) found.emplace_back(f);
  return found;
}

// 10000 -> "10 000".
std::string grouped(std::int64_t n) {
  std::string digits = std::to_string(n < 0 ? -n : n), out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ' ';
    out += digits[i];
  }
  return n < 0 ? "-" + out : out;
}

// The closing line of a run that finished.
std::string finished_line(const sph::Scene& scene, const sph::RunResult& r, const std::string& out_dir) {
  const std::string how = r.end_reason == "at_rest"
                              ? fmt::format("at rest at t = {:.4g} s", r.number("sim_time_s"))
                              : fmt::format("reached run.end_time = {:.4g} s", scene.run.end_time);
  return fmt::format("finished: {} after {} steps in {:.0f} s; summary in {}/summary.toml", how,
                     grouped(static_cast<std::int64_t>(r.number("steps"))), r.number("wall_time_s"), out_dir);
}

int run_main(int argc, char** argv, int& reraise);
}  // namespace

// A run stopped by SIGINT or SIGHUP ends by that signal once everything is written and MPI is
// finalised (run_main returned).
int main(int argc, char** argv) {
  int reraise = 0;
  const int code = run_main(argc, argv, reraise);
  if (reraise != 0) {
    std::signal(reraise, SIG_DFL);
    std::raise(reraise);
  }
  return code;
}

namespace {
int run_main(int argc, char** argv, int& reraise) {
  // Every rank parses the same arguments and scene, so bad input fails on all ranks alike
  // (rank 0 reports it); anything else that fails on one rank aborts them all.
  sph::parallel::MpiSession mpi(argc, argv);
  sph::parallel::Communicator& world = mpi.world();
  const bool root = world.rank() == 0;
  CLI::App app{"sph: SPH engine for dry granular flow (modified Bingham / Mohr-Coulomb)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "sph " SPH_VERSION, "print the engine version and exit");
  std::string scene_path, out_dir, restart_path;
  std::vector<std::string> sets;
  int threads = 0;
  bool quiet = false, overwrite = false;

  auto* run = app.add_subcommand("run", "run a scene");
  run->add_option("scene", scene_path, "scene TOML file (none with --restart)");
  run->add_option("--out", out_dir, "output folder (with --restart: the checkpoint's folder by default)");
  run->add_option("--restart", restart_path,
                  "continue the run of this checkpoint.h5 with its scene; --set may change run.end_time, "
                  "run.checkpoint_interval and run.snapshot_interval");
  run->add_option("--set", sets, "override a scene key: key=value")->take_all();
  run->add_option("--threads", threads, "threads per process")->check(CLI::PositiveNumber);
  run->add_flag("--quiet", quiet, "no progress line");
  run->add_flag("--overwrite", overwrite,
                "replace the run in --out (its summary, series, snapshots and checkpoint are deleted first)");

  auto* check = app.add_subcommand("check", "validate a scene and print derived quantities");
  check->add_option("scene", scene_path, "scene TOML file")->required();
  check->add_option("--set", sets, "override a scene key: key=value")->take_all();

  auto* keys = app.add_subcommand("keys", "print the reference of every scene key");
  bool markdown = false;
  keys->add_flag("--markdown", markdown, "as Markdown (docs/user/scenes.md)")->required();

  if (argc > 1 && argv[1][0] != '-') {
    const std::string given = argv[1];
    std::string nearest;
    std::size_t best = 3;  // at most two edits away
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands({})) {
      known = known || sub->get_name() == given;
      if (const std::size_t d = sph::edit_distance(given, sub->get_name()); d < best) {
        best = d;
        nearest = sub->get_name();
      }
    }
    if (!known) {
      if (root)
        std::fprintf(stderr, "sph: unknown subcommand '%s'%s; expected run, check or keys (see sph --help)\n",
                     given.c_str(), nearest.empty() ? "" : fmt::format(" (did you mean {}?)", nearest).c_str());
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return root ? app.exit(e) : 0;  // --help
    if (root) std::fprintf(stderr, "sph: %s (see sph --help)\n", e.what());
    return 2;
  }

  if (keys->parsed()) {
    if (root) std::fputs(sph::keys_markdown().c_str(), stdout);
    return 0;
  }
  if (run->parsed() && restart_path.empty() == scene_path.empty()) {
    if (root) std::fprintf(stderr, "sph: run: expected a scene file or --restart CHECKPOINT (got %s)\n",
                           restart_path.empty() ? "neither" : "both");
    return 2;
  }
  if (run->parsed() && restart_path.empty() && out_dir.empty()) {
    if (root) std::fprintf(stderr, "sph: run: --out is required (see sph --help)\n");
    return 2;
  }

  try {
    sph::io::Checkpoint checkpoint;
    sph::Scene scene;
    if (!restart_path.empty()) {
      if (!std::filesystem::is_regular_file(restart_path))
        throw sph::InputError(fmt::format("--restart {}: expected an existing checkpoint.h5", restart_path));
      try {
        checkpoint = sph::io::read_checkpoint(restart_path);
      } catch (const std::runtime_error& e) {
        throw sph::InputError(fmt::format("--restart {}: expected a readable checkpoint ({})", restart_path, e.what()));
      }
      scene = sph::restart_scene(checkpoint, sets, restart_path);
      if (out_dir.empty()) out_dir = std::filesystem::path(restart_path).parent_path().string();
      if (out_dir.empty()) out_dir = ".";
    } else {
      scene = sph::load_scene(scene_path, sets);
    }
    if (check->parsed()) {
      if (root) std::fputs(sph::check_scene(scene).c_str(), stdout);
      return 0;
    }
    // A restart into its checkpoint's folder continues that run; any other run into a folder
    // that holds one replaces it, which only --overwrite may do (and the old run's files go
    // first, so that no stale checkpoint.h5 stays beside the new results).
    namespace fs = std::filesystem;
    const bool continues = !restart_path.empty() && fs::exists(out_dir) &&
                           fs::equivalent(fs::path(restart_path).parent_path().empty() ? fs::path(".")
                                                                                       : fs::path(restart_path).parent_path(),
                                          out_dir);
    if (!continues) {
      const std::vector<std::string> found = run_files_in(out_dir);
      if (!found.empty() && !overwrite) {
        std::string list;
        for (const auto& f : found) list += (list.empty() ? "" : ", ") + f;
        throw sph::InputError(fmt::format("run: --out {}: holds another run ({}); expected a new or empty "
                                          "folder, or --overwrite to replace that run", out_dir, list));
      }
      world.any(false);  // every rank has looked before rank 0 deletes
      if (root)
        for (const auto& f : found) fs::remove(fs::path(out_dir) / f);
    }
    struct sigaction action {};
    action.sa_handler = on_stop_signal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    for (int sig : {SIGTERM, SIGINT, SIGHUP}) {
      struct sigaction was {};
      sigaction(sig, nullptr, &was);
      // Ignored on entry (nohup's SIGHUP, a background job's SIGINT): stays ignored.
      if (sig != SIGTERM && was.sa_handler == SIG_IGN) continue;
      sigaction(sig, &action, nullptr);
    }
    sph::RunOptions opt;
    opt.out_dir = out_dir;
    opt.threads = threads;
    opt.quiet = quiet;
    opt.progress = !quiet && root;
    opt.terminal = isatty(STDERR_FILENO);
    opt.comm = &world;
    opt.restart = restart_path.empty() ? nullptr : &checkpoint;
    opt.stop_request = &stop_requested;
    const sph::RunResult r = sph::run_scene(scene, opt);
    if (r.exit_code == 3) {
      if (root) std::fprintf(stderr, "sph: unstable run: %s\n", r.message.c_str());
      return 3;
    }
    if (r.exit_code == 4) {
      if (root) std::fprintf(stderr, "sph: %s: %s\n", r.end_reason.c_str(), r.message.c_str());
      if (r.stop_signal == SIGINT || r.stop_signal == SIGHUP) {
        if (world.size() == 1) reraise = r.stop_signal;  // mpirun reports its ranks' codes itself
        return 128 + r.stop_signal;
      }
      return 4;
    }
    if (!quiet && root) std::fprintf(stderr, "sph: %s\n", finished_line(scene, r, out_dir).c_str());
    return 0;
  } catch (const sph::InputError& e) {
    if (root) std::fprintf(stderr, "sph: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sph: error on rank %d: %s\n", world.rank(), e.what());
    if (world.size() > 1) world.abort(1);
    return 1;
  }
}
}  // namespace
