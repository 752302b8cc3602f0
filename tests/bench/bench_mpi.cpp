// make bench, MPI part: a 3D granular block of 200 000 particles (plus walls) on the ranks
// and threads it is launched with (mpirun -np R, OMP_NUM_THREADS=T). Prints, on rank 0, the
// median over `repeats` runs of the time per step, the material particle-steps/s, the share
// of the step spent inside communication calls (including the wait for the slowest rank),
// the halo fraction (halo particles / owned particles, summed over ranks), which the
// performance model in docs/user/hpc.md uses, and the CPU time per step (on a shared machine the
// wall time also counts the other users; the CPU time counts this run's work, MPI's busy
// waiting included).
#include <omp.h>

#include <algorithm>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "parallel/collectives.hpp"
#include "parallel/decomposition.hpp"
#include "parallel/mpi_communicator.hpp"
#include "sim/setup.hpp"

namespace {

using namespace sph;

struct Run {
  double step_s, comm_share, halo_fraction;
  int rebalances;
  double cpu_max_s, cpu_sum_s;  // CPU seconds per step: the busiest rank, all ranks
};

Run measure(parallel::Communicator& comm, const Scene& s, int steps) {
  Domain<3> dom = build_tank<3>(s);
  parallel::Decomposition<3> decomposition(comm);
  decomposition.distribute(dom.particles);
  auto solver = make_solver<3>(std::move(dom), granular_rheology(s));
  solver.set_partition(&decomposition);
  solver.evaluate();
  for (int k = 0; k < 3; ++k) solver.step();  // warm-up: lists sized, memory touched
  comm.max(0.0);                              // start together
  const double c0 = comm.seconds_communicating(), w0 = omp_get_wtime();
  const std::clock_t cpu0 = std::clock();
  for (int k = 0; k < steps; ++k)
    if (parallel::agree_on_failure(comm, solver.step())) {
      std::fprintf(stderr, "bench: run went unstable\n");
      comm.abort(3);
    }
  const double cpu = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
  const double wall = comm.max(omp_get_wtime() - w0);
  const double share = comm.sum(comm.seconds_communicating() - c0) / (comm.size() * wall);
  const double halo = comm.sum(double(decomposition.halo_particles()));
  const double owned = comm.sum(double(solver.P.n_owned()));
  return {wall / steps, share, halo / owned, decomposition.rebalances(), comm.max(cpu) / steps,
          comm.sum(cpu) / steps};
}

}  // namespace

int main(int argc, char** argv) {
  parallel::MpiSession mpi(argc, argv);
  parallel::Communicator& comm = mpi.world();
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 3;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 20;
  // As the serial bench: the block moves at 3 m/s so that lists are rebuilt as in a flow.
  Scene s;
  s.name = "bench-mpi";
  s.run.dimension = 3;
  s.resolution.dx = 0.005;
  s.tank.length = 1.0;
  s.tank.width = 0.2;
  s.tank.height = 0.375;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::free_slip;
  s.blocks.push_back({{0, 0, 0}, {0.5, 0.2, 0.25}, {3.0, 0, 0}});
  std::vector<Run> runs;
  for (int r = 0; r < repeats; ++r) runs.push_back(measure(comm, s, steps));
  std::sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.step_s < b.step_s; });
  const Run& m = runs[runs.size() / 2];
  if (comm.rank() == 0)
    std::printf("3D granular block, 200000 material: %d ranks x %d threads: %.3f s/step (min %.3f, max %.3f; "
                "median of %d x %d steps), %.3f M particle-steps/s, communication %.1f%%, halo fraction %.3f, "
                "rebalances %d; CPU s/step: busiest rank %.3f, all ranks %.3f\n",
                comm.size(), omp_get_max_threads(), m.step_s, runs.front().step_s, runs.back().step_s, repeats,
                steps, 200000.0 / m.step_s / 1e6, 100.0 * m.comm_share, m.halo_fraction, m.rebalances, m.cpu_max_s,
                m.cpu_sum_s);
  return 0;
}
