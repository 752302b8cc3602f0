// The flume scenes: static loads on a check dam, and the shipped scenes run at a coarse dx.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <fmt/format.h>

#include "scene/scene.hpp"
#include "sim/simulation.hpp"

namespace {

using namespace sph;

// A horizontal flume (slope 0) with a layer of depth H held at rest between the container's
// back wall and a check dam taller than H at the gate.
std::string static_layer(double H, double dx, int dimension, double phi) {
  const double Lc = 0.3, W = 0.06;
  return fmt::format(R"(
[run]
dimension = {}
end_time = 0.6
output_interval = 0.01
[resolution]
dx = {}
[material]
friction_angle = {}
[flume]
slope = 0.0
length = 1.0
width = {}
runout_length = 0.2
[container]
length = {}
volume = {}
height = 0.3
[[check_dams]]
distance = 0.0
height = {}
thickness = 0.04
)",
                     dimension, dx, phi, W, Lc, W * Lc * H, 2 * H, H);
}

// The hydrostatic thrust 1/2 rho g H^2 w on the dam, from the pressure lattice and from the
// momentum exchange with the dam's virtual particles, after the layer has settled. The
// exchange carries the deviatoric stress too, which Eq. 20 leaves undetermined at rest
// (tan(phi) p in the direction of whatever strain rate is left): `boundary_tol` states it.
void expect_hydrostatic_thrust(int dimension, double dx, double phi, double boundary_tol) {
  const double H = 0.06, W = 0.06;
  const Scene s = parse_scene(static_layer(H, dx, dimension, phi), {}, "static.toml");
  const RunResult r = run_scene(s, RunOptions{});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  const double expected = 0.5 * 1680.0 * 9.81 * H * H * W;
  const auto& f = r.series.named.at("structures/dam1/force");
  const auto& fb = r.series.named.at("structures/dam1/force_boundary");
  // The mean over the last 0.2 s (the layer at rest).
  const std::size_t n = f.size(), k0 = n - 20;
  double mf = 0, mfb = 0;
  for (std::size_t k = k0; k < n; ++k) mf += f[k] / (n - k0), mfb += fb[k] / (n - k0);
  EXPECT_NEAR(mf, expected, 0.05 * expected) << "pressure lattice";
  EXPECT_NEAR(mfb, expected, boundary_tol * expected) << "boundary momentum exchange";
  EXPECT_LT(r.number("max_wall_penetration_m"), 0.25 * dx);
}

// Frictionless (tau = 0): both measures see the pressure alone.
TEST(FlumeStatic, FrictionlessLayerPushesTheDamWithTheHydrostaticThrust) {
  expect_hydrostatic_thrust(2, 0.005, 0.0, 0.05);
}

// The paper's sand: the lattice (pressure) still reads the thrust within 5%; the exchange
// differs by the deviatoric stress at rest (measured +15% at dx = 5 mm, -6% at 2.5 mm).
TEST(FlumeStatic, SandLayerPushesTheDamWithTheHydrostaticThrust) {
  expect_hydrostatic_thrust(2, 0.005, 27.5, 0.25);
}

}  // namespace
