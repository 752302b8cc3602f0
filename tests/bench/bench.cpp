// make bench: particle-steps per second of the full scheme, the split between stages, and
// the neighbour count. Speed is measured here, never in timed tests.
#include <omp.h>

#include <time.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "sim/setup.hpp"

namespace {

using namespace sph;

double cpu_seconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

struct Figures {
  double rate;      // material particle-steps per second
  double cpu_rate;  // the same per CPU second of the process (all threads): robust to other load
  StageTimes split; // seconds per step
  double neighbours;
  double steps_per_build;
  std::size_t material, boundary;
};

template <int D, class Rheology>
Figures measure(const Scene& s, Rheology rheology, int steps) {
  auto solver = make_solver<D>(build_tank<D>(s), rheology);
  solver.evaluate();
  for (int k = 0; k < 3; ++k) solver.step();  // warm-up: lists sized, memory touched
  const StageTimes t0 = solver.stage_times();
  const auto builds0 = solver.list_rebuilds();
  const double w0 = omp_get_wtime();
  const double c0 = cpu_seconds();
  for (int k = 0; k < steps; ++k)
    if (solver.step()) { std::fprintf(stderr, "bench: run went unstable\n"); std::exit(3); }
  const double wall = omp_get_wtime() - w0;
  const double cpu = cpu_seconds() - c0;
  StageTimes t = solver.stage_times();
  auto per = [&](double a, double b) { return (a - b) / steps; };
  StageTimes split{per(t.neighbours, t0.neighbours), per(t.gradients, t0.gradients), per(t.walls, t0.walls),
                   per(t.forces, t0.forces), per(t.update, t0.update)};
  const double builds = std::max<double>(1.0, double(solver.list_rebuilds() - builds0));
  return {solver.P.n_material * double(steps) / wall, solver.P.n_material * double(steps) / cpu, split,
          double(solver.neighbour_pairs()) / solver.P.n_material, steps / builds, solver.P.n_material,
          solver.P.n_wall};
}

// `bench [repeats] [filter]`: only the cases whose name contains `filter` run.
const char* g_filter = "";

template <int D, class Rheology>
void report(const std::string& name, const Scene& s, Rheology rheology, int steps, int repeats) {
  if (name.find(g_filter) == std::string::npos) return;
  std::vector<Figures> runs;
  for (int r = 0; r < repeats; ++r) runs.push_back(measure<D>(s, rheology, steps));
  std::sort(runs.begin(), runs.end(), [](const Figures& a, const Figures& b) { return a.rate < b.rate; });
  const Figures& m = runs[runs.size() / 2];
  const double total = m.split.neighbours + m.split.gradients + m.split.walls + m.split.forces + m.split.update;
  std::printf("%-34s %8zu material %7zu boundary  %5.1f list entries  %4.1f steps/build  %6.3f M particle-steps/s (median of %d; min %.3f, max %.3f)\n",
              name.c_str(), m.material, m.boundary, m.neighbours, m.steps_per_build, m.rate / 1e6, repeats,
              runs.front().rate / 1e6, runs.back().rate / 1e6);
  std::vector<double> cpu;
  for (const auto& r : runs) cpu.push_back(r.cpu_rate);
  std::sort(cpu.begin(), cpu.end());
  std::printf("%-34s   per CPU second (all threads; robust to other load): %.3f M particle-steps (median)\n", "",
              cpu[cpu.size() / 2] / 1e6);
  std::printf("%-34s   per step: neighbours %.1f%%  gradients+stress %.1f%%  walls %.1f%%  forces+shift %.1f%%  update %.1f%%  (%.1f ms)\n",
              "", 100 * m.split.neighbours / total, 100 * m.split.gradients / total, 100 * m.split.walls / total,
              100 * m.split.forces / total, 100 * m.split.update / total, 1e3 * total);
}

// The block moves at 3 m/s, about the flume's flow speed, so that the Verlet lists are rebuilt
// as often as in a real flow (a block at rest would never rebuild them).
Scene granular_block(int dim, double lx, double ly, double lz, double dx) {
  Scene s;
  s.name = "bench";
  s.run.dimension = dim;
  s.resolution.dx = dx;
  s.tank.length = 2.0 * lx;
  s.tank.width = ly;
  s.tank.height = 1.5 * lz;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::free_slip;
  s.blocks.push_back({{0, 0, 0}, {lx, ly, lz}, {3.0, 0, 0}});
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 3;
  if (argc > 2) g_filter = argv[2];
  std::printf("threads: %d\n", omp_get_max_threads());
  {
    const Scene s = granular_block(3, 0.4, 0.2, 0.16, 0.005);
    report<3>("3D granular column (shifting on)", s, granular_rheology(s), 20, repeats);
  }
  {
    const Scene s = granular_block(2, 1.0, 0.0, 0.2, 0.002);
    report<2>("2D granular column (shifting on)", s, granular_rheology(s), 100, repeats);
  }
  {
    // DualSPHysics 5.4's own 3D dam break: tank 1.6 x 0.67 x 0.4, column 0.4 x 0.67 x 0.3,
    // dx = 8.5 mm, c = 33.5 m/s, no shifting. Reference: 0.28 M fluid particle-steps/s.
    Scene s;
    s.name = "dambreak3d";
    s.run.dimension = 3;
    s.resolution.dx = 0.0085;
    s.material.model = MaterialModel::newtonian;
    s.material.density = 1000.0;
    s.material.viscosity = 1e-3;
    s.numerics.sound_speed = 33.5;
    s.numerics.shifting = false;
    s.tank = {1.6, 0.67, 0.4, WallKind::no_slip, 0.0, WallKind::no_slip, false};
    // The column starts at 2 m/s towards the open side, so the lists see a flow.
    s.blocks.push_back({{0, 0, 0}, {0.4, 0.67, 0.3}, {2.0, 0, 0}});
    report<3>("3D dam break (Newtonian, no shift)", s, Newtonian{1e-3}, 20, repeats);
  }
}
