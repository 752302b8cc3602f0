// The floor-shear closure (WallStressPass) in an impact: a sand block slides down a 26 deg
// slope on a no-slip floor (phi = 27.5 deg brakes it at g (cos tan(phi) - sin) = 0.28 m/s2)
// at 2 m/s into the tank's end wall. In front of the wall the pressure rises steeply along the
// floor while the material is brought to rest: that gradient is balanced by the deceleration,
// not by the floor. While the material there still moves into the wall, Coulomb's law says the
// floor's shear on it points up the slope (tau_xz > 0 on the floor particles below it).
// The closure continues the material's own shear <tau> across the floor, so wherever that
// shear holds the material back, the floor's must too. Continued without a bound, the static
// balance G = <c^2 grad rho - rho g> read the impact's gradient as basal shear and turned the
// floor's shear down the slope at its cap in 21 of 174 such samples (least sum -1.69e5 Pa,
// 15 ms after first contact, the material above still moving in at 1.5-2 m/s); bounded by
// rho |g| (docs/theory/numerical-choices.md), in none. The material itself rings after the
// impact and its own shear turns for a few samples; those are not the closure's to hold.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "geometry/tank.hpp"
#include "scene/scene.hpp"
#include "sim/setup.hpp"

namespace {

using namespace sph;

TEST(FloorShear, ABlockSlidingIntoAWallOnASlopeIsHeldBackByTheFloorInFrontOfIt) {
  const double dx = 0.01, L = 0.8;
  Scene s;
  s.name = "slide";
  s.run.dimension = 2;
  s.resolution.dx = dx;
  s.gravity.angle = 26.0;
  s.tank.length = L;
  s.tank.height = 0.4;
  s.tank.floor = WallKind::no_slip;
  s.tank.walls = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {0.4, 0, 0.05}, {2.0, 0, 0}});
  Domain<2> d = build_tank<2>(s);
  auto solver = make_solver<2>(std::move(d), granular_rheology(s));
  const auto& P = solver.P;
  const auto& kernel = solver.kernel();
  // In front of the wall, x in (L - 10 dx, L - dx): the floor particles' tau_xz under material
  // (p_w > 0), summed; and the mean velocity along the slope of the material within 1.5 dx of
  // the floor. A sample counts while that material moves into the wall (> 5 cm/s) and the
  // material's own shear at those floor particles holds it back: the closure continues that
  // shear, so there the floor's must hold it back too.
  double least = 1e300, least_t = 0.0;
  int moving = 0, reversed = 0, turned = 0;
  while (solver.time() < 0.6) {
    ASSERT_FALSE(solver.step().has_value());
    if (solver.steps() % 10) continue;
    // Over those floor particles: their tau_xz, and the shear the closure continues, the
    // Shepard average of the material's tau_xz at each.
    double sum = 0.0, tau = 0.0;
    int floor = 0;
    for (std::size_t w = P.n_material; w < P.n_owned(); ++w) {
      const Vec<2>& x = P.x[w];
      if (x[1] > 0.0 || x[0] <= L - 10 * dx || x[0] >= L - dx || P.p[w] <= 0.0) continue;
      sum += P.sigma[w](0, 1);
      ++floor;
      double ws = 0.0, ts = 0.0;
      for (std::size_t i = 0; i < P.n_material; ++i) {
        const double W = kernel.W((P.x[i] - x).norm());
        ws += W;
        ts += W * P.sigma[i](0, 1);
      }
      if (ws > 0.0) tau += ts / ws;
    }
    double u = 0.0;
    int near = 0;
    for (std::size_t i = 0; i < P.n_material; ++i) {
      const Vec<2>& x = P.x[i];
      if (x[0] <= L - 10 * dx || x[0] >= L - dx || x[1] >= 1.5 * dx) continue;
      u += P.v[i][0];
      ++near;
    }
    if (floor < 5 || near < 3 || u / near < 0.05) continue;
    if (tau <= 0.0) {
      ++turned;  // the material's own shear turned: the closure has nothing to hold
      continue;
    }
    ++moving;
    reversed += sum < 0.0;
    if (sum < least) least = sum, least_t = solver.time();
  }
  std::printf("floor shear in front of the wall while the material moves in and its shear holds it back: %d "
              "samples (%d more with the material's shear turned), %d with the floor's turned down the slope; "
              "least sum %.4g Pa at t = %.3f s\n",
              moving, turned, reversed, least, least_t);
  ASSERT_GT(moving, 100);
  EXPECT_EQ(reversed, 0) << "the floor's shear turned down the slope under material held back by its own shear";
}

}  // namespace
