// Sleep (numerics.sleep): material at rest with its neighbours is not computed until
// something near it moves. A layer resting on the floor of a 2D tank falls asleep; a block
// thrown along the floor at 1.5 m/s hits it and wakes it (tests/mpi/sleep-wake.toml, which the
// MPI tests run across ranks and from a checkpoint).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <omp.h>

#include "geometry/tank.hpp"
#include "scene/scene.hpp"
#include "sim/setup.hpp"
#include "sim/simulation.hpp"

namespace {

using namespace sph;

constexpr double kDx = 0.005;
constexpr double kLayerStart = 0.3;  // m: the resting layer spans x in [0.3, 0.5] (sleep-wake.toml)

// The scene of tests/mpi, with sleep on or off.
Scene sleep_wake(bool sleep) {
  return load_scene(std::string(SPH_SOURCE_DIR) + "/tests/mpi/sleep-wake.toml",
                    {sleep ? "numerics.sleep=true" : "numerics.sleep=false"});
}

using GranularSolver = Solver<2, BinghamMohrCoulomb>;

GranularSolver solver_of(const Scene& s) { return make_solver<2>(build_tank<2>(s), granular_rheology(s)); }

void advance(GranularSolver& solver, double t_end) {
  while (solver.time() < t_end - 1e-12) {
    const auto failure = solver.step();
    ASSERT_FALSE(failure) << failure->cause;
  }
}

bool in_layer(const GranularSolver& solver, std::size_t i) { return solver.P.x_n[i][0] > kLayerStart - 1e-9; }

}  // namespace

// Before the block arrives (it reaches the layer at about 0.13 s), much of the resting layer
// sleeps: v = 0, and its pair sums are skipped, not recomputed and masked (a sentinel written
// into a sleeping particle's kernel sum survives a step). The impact then wakes the layer's
// upstream end, which moves by more than two spacings.
TEST(Sleep, ARestingLayerSleepsAndAnImpactWakesIt) {
  // 480 particles: one thread, as sph runs a scene this small (more only wait on each other).
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  GranularSolver solver = solver_of(sleep_wake(true));
  solver.evaluate();
  advance(solver, 0.1);
  const auto& P = solver.P;
  std::size_t layer = 0, asleep = 0, sentinel = P.n_material;
  std::vector<Vec<2>> x0(P.n_material);
  for (std::size_t i = 0; i < P.n_material; ++i) {
    x0[i] = P.x_n[i];
    if (!in_layer(solver, i)) {
      EXPECT_FALSE(solver.asleep(i)) << "a particle of the thrown block sleeps at x = " << P.x_n[i][0];
      continue;
    }
    ++layer;
    if (!solver.asleep(i)) continue;
    ++asleep;
    EXPECT_EQ(P.v_n[i].squaredNorm(), 0.0);
    if (P.x_n[i][0] < 0.45) sentinel = i;  // not at the slumping far end
  }
  std::printf("at 0.1 s: %zu of the layer's %zu particles asleep\n", asleep, layer);
  EXPECT_GT(asleep, layer / 3);  // 48% measured; its free ends slump and stay awake
  ASSERT_LT(sentinel, P.n_material);
  const double w = P.kernel_sum[sentinel];
  solver.P.kernel_sum[sentinel] = -1.0;
  advance(solver, solver.time() + solver.dt());
  EXPECT_EQ(P.kernel_sum[sentinel], -1.0) << "the first pass computed a sleeping particle";
  solver.P.kernel_sum[sentinel] = w;

  advance(solver, 0.4);
  std::size_t upstream = 0, moved = 0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    if (x0[i][0] < kLayerStart - 1e-9 || x0[i][0] > kLayerStart + 0.03) continue;
    ++upstream;
    moved += (P.x_n[i] - x0[i]).norm() > 2.0 * kDx;
  }
  std::printf("by 0.4 s: %zu of the %zu particles of the layer's upstream 0.03 m moved > 2 dx\n", moved, upstream);
  EXPECT_GT(moved, upstream / 2);
  omp_set_num_threads(threads);
}

// Sleep changes the answer by less than the tolerances a design value needs: the energy
// dissipated, the front and the final potential energy of the run with sleep against the run
// without, while the run with sleep ends with nearly all the material asleep.
TEST(Sleep, KeepsTheAnswerOfTheRunWithout) {
  const RunResult on = run_scene(sleep_wake(true), {});
  const RunResult off = run_scene(sleep_wake(false), {});
  ASSERT_EQ(on.exit_code, 0) << on.message;
  ASSERT_EQ(off.exit_code, 0) << off.message;
  for (const char* key : {"energy.dissipated_final_j", "energy.potential_final_j", "front_position_m"}) {
    const double a = on.number(key), b = off.number(key);
    std::printf("%s: %.6g with sleep, %.6g without (%+.2f%%)\n", key, a, b, 100.0 * (a - b) / b);
    EXPECT_NEAR(a, b, 0.02 * std::abs(b)) << key;
  }
  EXPECT_GT(on.number("sleep.asleep_fraction_final"), 0.95);
  EXPECT_FALSE(off.has("sleep.asleep_fraction_final"));
  EXPECT_DOUBLE_EQ(on.number("mass_final_kg"), on.number("mass_initial_kg"));
}
