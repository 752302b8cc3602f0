// No-slip walls (fixed virtual particles, Adami et al. 2012) in the solver's step order: the
// first pass must differentiate the material's velocity against walls extrapolated from that
// same state, not from the previous step's (README, "Numerical choices").
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "geometry/tank.hpp"
#include "sim/setup.hpp"

namespace {

using namespace sph;

Scene sliding_block(int dim) {
  Scene s;
  s.name = "walls";
  s.run.dimension = dim;
  s.resolution.dx = 0.02;
  s.tank.length = 0.1;
  s.tank.width = 0.1;
  s.tank.height = 0.15;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {0.1, 0.1, 0.1}, {0, 0, 0}});
  return s;
}

// A block that moves uniformly at U along x. evaluate() recomputes the first pass from the
// material state (x_n, v_n, rho_n), which the two calls share; only the walls carry over from
// one call to the next. With the walls extrapolated after the first pass, the first call
// differentiated against walls at rest and the second against walls at -U.
template <int D>
void check_walls_current() {
  const Scene s = sliding_block(D);
  auto solver = make_solver<D>(build_tank<D>(s), granular_rheology(s));
  Vec<D> U = Vec<D>::Zero();
  U[0] = 0.3;
  for (std::size_t i = 0; i < solver.P.n_material; ++i) solver.P.v_n[i] = U;

  solver.evaluate();
  const std::vector<Mat<D>> first(solver.P.grad_v.begin(), solver.P.grad_v.end());
  solver.evaluate();
  double scale = 0.0, diff = 0.0;
  for (std::size_t i = 0; i < solver.P.n_material; ++i) {
    scale = std::max(scale, solver.P.grad_v[i].norm());
    diff = std::max(diff, (solver.P.grad_v[i] - first[i]).norm());
  }
  ASSERT_GT(scale, 1.0);  // the no-slip walls shear the block: |grad v| ~ U / dx
  EXPECT_LT(diff, 1e-12 * scale);

  // No-slip: every wall particle with material in reach moves at -U (the Shepard average of a
  // uniform field is exact), and the first layer sees du/dz > 0 over the floor.
  std::size_t walls_seen = 0;
  for (std::size_t w = solver.P.n_material; w < solver.P.n_owned(); ++w) {
    if (solver.P.v[w].isZero(0.0)) continue;  // no material in reach
    ++walls_seen;
    EXPECT_LT((solver.P.v[w] + U).norm(), 1e-12) << "wall " << w;
  }
  EXPECT_GT(walls_seen, 0u);
  for (std::size_t i = 0; i < solver.P.n_material; ++i) {
    if (solver.P.x_n[i][D - 1] >= s.resolution.dx) continue;
    EXPECT_GT(solver.P.grad_v[i](0, D - 1), 0.0) << "particle " << i;
  }
}

}  // namespace

TEST(NoSlipWalls, FirstPassSeesCurrentWallVelocity2D) { check_walls_current<2>(); }
TEST(NoSlipWalls, FirstPassSeesCurrentWallVelocity3D) { check_walls_current<3>(); }
