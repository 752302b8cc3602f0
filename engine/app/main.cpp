// sph: runs or checks one scene, or prints the reference of the scene keys. Exit codes:
// 0 success, 1 internal error, 2 bad input, 3 unstable run, 4 terminated by SIGTERM
// (checkpoint.h5 written).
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
#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace {
// Slurm sends SIGTERM before it kills a job: the run loop sees this, writes a checkpoint and
// stops (simulation.hpp, RunOptions::stop_request).
volatile std::sig_atomic_t stop_requested = 0;
extern "C" void on_sigterm(int) { stop_requested = 1; }
}  // namespace

int main(int argc, char** argv) {
  // Every rank parses the same arguments and scene, so bad input fails on all ranks alike
  // (rank 0 reports it); anything else that fails on one rank aborts them all.
  sph::parallel::MpiSession mpi(argc, argv);
  sph::parallel::Communicator& world = mpi.world();
  const bool root = world.rank() == 0;
  CLI::App app{"sph: SPH engine for dry granular flow (modified Bingham / Mohr-Coulomb)"};
  app.require_subcommand(1);
  std::string scene_path, out_dir, restart_path;
  std::vector<std::string> sets;
  int threads = 0;
  bool quiet = false;

  auto* run = app.add_subcommand("run", "run a scene");
  run->add_option("scene", scene_path, "scene TOML file (none with --restart)");
  run->add_option("--out", out_dir, "output folder (with --restart: the checkpoint's folder by default)");
  run->add_option("--restart", restart_path,
                  "continue the run of this checkpoint.h5 with its scene; --set may change run.end_time, "
                  "run.checkpoint_interval and run.snapshot_interval");
  run->add_option("--set", sets, "override a scene key: key=value")->take_all();
  run->add_option("--threads", threads, "threads per process")->check(CLI::PositiveNumber);
  run->add_flag("--quiet", quiet, "no progress line");

  auto* check = app.add_subcommand("check", "validate a scene and print derived quantities");
  check->add_option("scene", scene_path, "scene TOML file")->required();
  check->add_option("--set", sets, "override a scene key: key=value")->take_all();

  auto* keys = app.add_subcommand("keys", "print the reference of every scene key");
  bool markdown = false;
  keys->add_flag("--markdown", markdown, "as Markdown (docs/user/scenes.md)")->required();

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
    struct sigaction action {};
    action.sa_handler = on_sigterm;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(SIGTERM, &action, nullptr);
    sph::RunOptions opt;
    opt.out_dir = out_dir;
    opt.threads = threads;
    opt.quiet = quiet;
    opt.progress = !quiet && root && isatty(STDERR_FILENO);
    opt.comm = &world;
    opt.restart = restart_path.empty() ? nullptr : &checkpoint;
    opt.stop_request = &stop_requested;
    const sph::RunResult r = sph::run_scene(scene, opt);
    if (r.exit_code == 3) {
      if (root) std::fprintf(stderr, "sph: unstable run: %s\n", r.message.c_str());
      return 3;
    }
    if (r.exit_code == 4) {
      if (root) std::fprintf(stderr, "sph: terminated: %s\n", r.message.c_str());
      return 4;
    }
    if (!quiet && root) std::fprintf(stderr, "sph: %s, summary in %s/summary.toml\n", r.end_reason.c_str(), out_dir.c_str());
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
