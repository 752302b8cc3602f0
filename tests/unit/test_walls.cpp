// No-slip walls (fixed virtual particles, Adami et al. 2012) in the solver's step order: the
// first pass must differentiate the material's velocity against walls extrapolated from that
// same state, not from the previous step's (docs/theory/numerical-choices.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <numbers>
#include <utility>
#include <vector>

#include "core/neighbours.hpp"
#include "core/pair_loop.hpp"
#include "core/passes.hpp"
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

// WallStressPass: the wall's deviatoric stress continues the material's linear stress field
// across the wall where the tangential balance needs it (a layer on a slope), and adds no
// shear where pressure carries it (a column at rest against a vertical wall).
namespace {

struct WallScene {
  Particles<2> P;
  double dx = 0.01, rho0 = 1680.0, c = 35.0;
};

// Material on a lattice in the half-plane s > 0 of the coordinate `normal_axis`, walls in
// three layers below s = 0; fields from stress(x), pressure(x) and grad_rho.
WallScene wall_scene(int normal_axis, const std::function<Mat<2>(const Vec<2>&)>& tau,
                     const std::function<double(const Vec<2>&)>& pressure, const Vec<2>& grad_rho,
                     const std::function<double(const Vec<2>&)>& wall_pressure) {
  WallScene W;
  auto& P = W.P;
  std::vector<Vec<2>> xm, xw;
  const int along = 30, deep = 8;
  for (int a = 0; a < along; ++a) {
    for (int k = 0; k < deep; ++k) {
      Vec<2> x;
      x[1 - normal_axis] = (a + 0.5) * W.dx;
      x[normal_axis] = (k + 0.5) * W.dx;
      xm.push_back(x);
    }
    for (int k = 0; k < 3; ++k) {
      Vec<2> x;
      x[1 - normal_axis] = (a + 0.5) * W.dx;
      x[normal_axis] = -(k + 0.5) * W.dx;
      xw.push_back(x);
    }
  }
  P.n_material = xm.size();
  P.n_wall = xw.size();
  P.resize_all(xm.size() + xw.size());
  for (std::size_t i = 0; i < P.size(); ++i) {
    const bool wall = i >= P.n_material;
    const Vec<2> x = wall ? xw[i - P.n_material] : xm[i];
    P.x[i] = x;
    P.rho[i] = W.rho0;
    P.mass[i] = W.rho0 * W.dx * W.dx;
    P.v[i].setZero();
    P.p[i] = wall ? wall_pressure(x) : pressure(x);
    P.sigma[i] = wall ? Mat<2>(-P.p[i] * Mat<2>::Identity()) : Mat<2>(tau(x) - P.p[i] * Mat<2>::Identity());
    P.grad_rho[i] = wall ? Vec<2>::Zero() : grad_rho;
  }
  return W;
}

// The walls' deviatoric stress after WallStressPass, for the walls away from the lattice ends.
std::vector<std::pair<Vec<2>, Mat<2>>> wall_stress(WallScene& W, const Vec<2>& gravity, int normal_axis) {
  auto& P = W.P;
  const WendlandC2<2> kernel(1.75 * W.dx);
  CellGrid<2> grid;
  grid.build(P.x, kernel.support());
  NeighbourList nl;
  nl.build(grid, P.x, P.n_material, P.n_owned(), kernel.support(),
           [&](std::size_t, std::size_t j) { return j < P.n_material; });
  const BinghamMohrCoulomb rheology{std::tan(27.5 * std::numbers::pi / 180.0), 0.0, 0.0, 1e-3};
  WallStressPass<2, BinghamMohrCoulomb> pass{P, LinearEos{W.c, W.rho0}, rheology, gravity};
  pair_loop<2>(P.x, nl, kernel, P.n_material, P.n_owned(), pass);
  std::vector<std::pair<Vec<2>, Mat<2>>> out;
  for (std::size_t w = P.n_material; w < P.n_owned(); ++w) {
    const double t = P.x[w][1 - normal_axis];
    if (t < 5 * W.dx || t > 25 * W.dx) continue;
    out.push_back({P.x[w], P.sigma[w] + P.p[w] * Mat<2>::Identity()});
  }
  return out;
}

}  // namespace

// A layer H deep on a 26 deg slope (x downslope, z normal): tau_xz = rho g sin(theta) (H - z)
// and p = rho g cos(theta) (H - z) are linear, so the wall at depth z_w < 0 must carry
// rho g sin(theta) (H - z_w), the field continued. The plain Shepard average gives the value
// at the material's mean position instead, short by rho g sin(theta) |z_w - <z>|.
TEST(NoSlipWalls, WallShearContinuesTheLayerOnASlope) {
  const double theta = 26.0 * std::numbers::pi / 180.0, g = 9.81, H = 0.08, rho = 1680.0, c = 35.0;
  const Vec<2> gravity(g * std::sin(theta), -g * std::cos(theta));
  auto tau = [&](const Vec<2>& x) {
    Mat<2> t = Mat<2>::Zero();
    t(0, 1) = t(1, 0) = rho * g * std::sin(theta) * (H - x[1]);
    return t;
  };
  auto p = [&](const Vec<2>& x) { return rho * g * std::cos(theta) * (H - x[1]); };
  WallScene W = wall_scene(1, tau, p, Vec<2>(0.0, -rho * g * std::cos(theta) / (c * c)), p);
  const auto walls = wall_stress(W, gravity, 1);
  ASSERT_EQ(walls.size(), 3u * 20u);
  for (const auto& [x, t] : walls) {
    const double expected = rho * g * std::sin(theta) * (H - x[1]);
    EXPECT_NEAR(t(0, 1), expected, 1e-9 * expected) << "wall at z = " << x[1];
    EXPECT_NEAR(t(1, 0), expected, 1e-9 * expected);
    EXPECT_NEAR(t(0, 0), 0.0, 1e-9 * expected);
    EXPECT_NEAR(t(1, 1), 0.0, 1e-9 * expected);
  }
}

// A floor on a 26 deg slope (x downslope, z normal) under material at rest whose pressure
// carries its whole weight, as a liquid's would: grad p = rho g, with a part along the floor.
// Then G = c^2 grad rho - rho g = 0 and the floor gets no shear stress: it is the layer's
// tangential weight *less* its pressure gradient that the floor carries, not rho g_t alone
// (that would give rho g sin(theta) d here). And a wall never holds more than Coulomb friction
// on its own pressure (the cap of Eq. 20).
TEST(NoSlipWalls, NoFloorShearUnderALiquidAtRestOnASlopeAndCapAtYield) {
  const double g = 9.81, H = 0.3, rho = 1680.0, c = 35.0;
  const double theta = 26.0 * std::numbers::pi / 180.0;
  const Vec<2> slope(g * std::sin(theta), -g * std::cos(theta));
  auto zero = [](const Vec<2>&) { return Mat<2>::Zero().eval(); };
  auto p = [&](const Vec<2>& x) { return rho * g * std::cos(theta) * H + rho * slope.dot(x); };
  WallScene W = wall_scene(1, zero, p, Vec<2>(rho * slope / (c * c)), p);
  const auto floor = wall_stress(W, slope, 1);
  ASSERT_EQ(floor.size(), 3u * 20u);
  for (const auto& [x, t] : floor) EXPECT_LT(t.norm(), 1e-9 * rho * g * H) << x.transpose();

  // The slope's layer with its wall pressure a tenth of the material's: capped at tan(phi) p_w.
  const double Hl = 0.08;
  auto tau = [&](const Vec<2>& x) {
    Mat<2> t = Mat<2>::Zero();
    t(0, 1) = t(1, 0) = rho * g * std::sin(theta) * (Hl - x[1]);
    return t;
  };
  auto pl = [&](const Vec<2>& x) { return rho * g * std::cos(theta) * (Hl - x[1]); };
  auto weak = [&](const Vec<2>& x) { return 0.1 * pl(x); };
  WallScene L = wall_scene(1, tau, pl, Vec<2>(0.0, -rho * g * std::cos(theta) / (c * c)), weak);
  for (const auto& [x, t] : wall_stress(L, slope, 1)) {
    const double yield = std::tan(27.5 * std::numbers::pi / 180.0) * weak(x);
    EXPECT_NEAR(strain_rate_norm<2>(t), yield, 1e-9 * yield) << "wall at z = " << x[1];
  }
}

// The continuation is the static balance, and a layer at rest never needs more of it than
// rho |g|: |G_t| = rho g sin(alpha), alpha the free surface's inclination. Along a level floor
// under material whose pressure rises along the floor by k rho g per metre (an impact front:
// k = 5-10), the floor's shear grows with k up to k = 1 and no further, and keeps its sign.
TEST(NoSlipWalls, FloorShearContinuationIsBoundedByTheWeight) {
  const double g = 9.81, H = 1.0, rho = 1680.0, c = 35.0;
  const Vec<2> gravity(0.0, -g);
  auto zero = [](const Vec<2>&) { return Mat<2>::Zero().eval(); };
  auto floor_shear = [&](double k) {
    auto p = [&](const Vec<2>& x) { return rho * g * (H - x[1]) + k * rho * g * x[0]; };
    WallScene W = wall_scene(1, zero, p, Vec<2>(k * rho * g / (c * c), -rho * g / (c * c)), p);
    std::vector<double> t;
    for (const auto& [x, s] : wall_stress(W, gravity, 1)) t.push_back(s(0, 1));
    return t;
  };
  const auto below = floor_shear(0.8), above = floor_shear(5.0), far = floor_shear(50.0);
  ASSERT_EQ(below.size(), 3u * 20u);
  for (std::size_t w = 0; w < below.size(); ++w) {
    const double at_bound = below[w] / 0.8;
    ASSERT_LT(at_bound, -1.0);  // the continuation acts: tau_xz = rho g k <z_f - z_w> (<x_w - x_f> . n < 0)
    EXPECT_NEAR(above[w], at_bound, 1e-9 * std::abs(at_bound)) << "wall " << w;
    EXPECT_NEAR(far[w], at_bound, 1e-9 * std::abs(at_bound)) << "wall " << w;
  }
}
