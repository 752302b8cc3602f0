// sph: runs or checks one scene (DESIGN.md, "Contracts"). Exit codes: 0 success, 1 internal
// error, 2 bad input, 3 unstable run.
#include <unistd.h>

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "parallel/mpi_communicator.hpp"
#include "scene/scene.hpp"
#include "sim/simulation.hpp"

int main(int argc, char** argv) {
  // Every rank parses the same arguments and scene, so bad input fails on all ranks alike
  // (rank 0 reports it); anything else that fails on one rank aborts them all.
  sph::parallel::MpiSession mpi(argc, argv);
  sph::parallel::Communicator& world = mpi.world();
  const bool root = world.rank() == 0;
  CLI::App app{"sph: SPH engine for dry granular flow (modified Bingham / Mohr-Coulomb)"};
  app.require_subcommand(1);
  std::string scene_path, out_dir;
  std::vector<std::string> sets;
  int threads = 0;
  bool quiet = false;

  auto* run = app.add_subcommand("run", "run a scene");
  run->add_option("scene", scene_path, "scene TOML file")->required();
  run->add_option("--out", out_dir, "output folder")->required();
  run->add_option("--set", sets, "override a scene key: key=value")->take_all();
  run->add_option("--threads", threads, "threads per process")->check(CLI::PositiveNumber);
  run->add_flag("--quiet", quiet, "no progress line");

  auto* check = app.add_subcommand("check", "validate a scene and print derived quantities");
  check->add_option("scene", scene_path, "scene TOML file")->required();
  check->add_option("--set", sets, "override a scene key: key=value")->take_all();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return root ? app.exit(e) : 0;  // --help
    if (root) std::fprintf(stderr, "sph: %s (see sph --help)\n", e.what());
    return 2;
  }

  try {
    const sph::Scene scene = sph::load_scene(scene_path, sets);
    if (check->parsed()) {
      if (root) std::fputs(sph::check_scene(scene).c_str(), stdout);
      return 0;
    }
    sph::RunOptions opt;
    opt.out_dir = out_dir;
    opt.threads = threads;
    opt.quiet = quiet;
    opt.progress = !quiet && root && isatty(STDERR_FILENO);
    opt.comm = &world;
    const sph::RunResult r = sph::run_scene(scene, opt);
    if (r.exit_code == 3) {
      if (root) std::fprintf(stderr, "sph: unstable run: %s\n", r.message.c_str());
      return 3;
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
