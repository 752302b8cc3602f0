// Granular validation: hydrostatic columns, the infinite incline, column collapse, and the
// hard cases (fast impact, long static pile, extreme friction angles, cohesion).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "scenes.hpp"
#include "geometry/flume.hpp"
#include "probes/probes.hpp"
#include "sim/setup.hpp"
#include "sim/simulation.hpp"

namespace {

using namespace sph;
constexpr double g = 9.81;

template <int D>
Solver<D, BinghamMohrCoulomb> granular_solver(const Scene& s) {
  return make_solver<D>(build_tank<D>(s), granular_rheology(s));
}

template <int D, class S>
void advance(S& solver, double t_end) {
  solver.evaluate();
  while (solver.time() < t_end - 1e-12) {
    const auto failure = solver.step();
    ASSERT_FALSE(failure) << failure->cause << " (particle " << failure->particle << ")";
  }
}

// Pressure at the floor under the central half of the column: the first particle layer,
// extrapolated down by half a spacing with the hydrostatic gradient.
template <int D, class S>
double base_pressure(const S& solver, double width, double dx, double rho0) {
  double sum = 0.0;
  int n = 0;
  const auto& P = solver.P;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    bool central = P.x_n[i][D - 1] < dx;
    for (int a = 0; a < D - 1; ++a) central = central && std::abs(P.x_n[i][a] - 0.5 * width) < 0.25 * width;
    if (!central) continue;
    sum += solver.eos().pressure(P.rho_n[i]);
    ++n;
  }
  return sum / n + rho0 * g * 0.5 * dx;
}

template <int D, class S>
Vec<D> centre_of_mass(const S& solver) {
  Vec<D> c = Vec<D>::Zero();
  double m = 0.0;
  for (std::size_t i = 0; i < solver.P.n_material; ++i) {
    c += solver.P.mass[i] * solver.P.x_n[i];
    m += solver.P.mass[i];
  }
  return c / m;
}

template <int D>
void check_column(double width, double height, double dx, double t_end,
                  WallKind walls = WallKind::no_slip) {
  Scene s = sph::testing::granular_column(D, width, height, dx, t_end);
  s.tank.walls = walls;
  auto solver = granular_solver<D>(s);
  const Vec<D> c0 = centre_of_mass<D>(solver);
  const double m0 = total_mass(solver.P);
  advance<D>(solver, t_end);
  const double rho0 = s.material.density;
  const double expected = rho0 * g * height;
  EXPECT_NEAR(base_pressure<D>(solver, width, dx, rho0), expected, 0.02 * expected);
  EXPECT_LT(max_speed(solver.P), 1e-2);
  EXPECT_EQ(total_mass(solver.P), m0);
  // No drift: the centre of mass stays within 0.15 spacings of where it started. Particle
  // shifting (Eq. 28) lifts a column at rest by about 0.1 dx in 10 s; without it, < 0.01 dx.
  EXPECT_LT((centre_of_mass<D>(solver) - c0).norm(), 0.15 * dx);
}

}  // namespace

TEST(Hydrostatic, Column2D) { check_column<2>(0.2, 0.2, 0.01, 2.0); }
// Free-slip side walls, as in the paper's flume.
TEST(Hydrostatic, Column3D) { check_column<3>(0.1, 0.2, 0.02, 2.0, WallKind::free_slip); }

// No-slip side walls in 3D: four vertical edges and four floor corners where two or three
// no-slip walls meet (a baffle has the same edges). With the walls' no-slip velocity one step
// older than the material state the first pass differentiates, the chatter of Eq. 20 grows
// there: 6-13 cm/s from 0.5 s on and a base pressure up to 1.98 rho g H in this scene
// (docs/theory/numerical-choices.md). As the walls are extrapolated, the chatter (period two
// steps) stays below 1.2 cm/s (free-slip walls: 0.55 cm/s) and the base pressure at 2 s within
// 1% of rho g H.
TEST(Hydrostatic, Column3DNoSlipSideWalls) {
  const double width = 0.1, height = 0.2, dx = 0.02, t_end = 2.0;
  Scene s = sph::testing::granular_column(3, width, height, dx, t_end);
  ASSERT_EQ(s.tank.walls, WallKind::no_slip);
  auto solver = granular_solver<3>(s);
  const Vec<3> c0 = centre_of_mass<3>(solver);
  const double m0 = total_mass(solver.P);
  double v_late = 0.0;  // the largest speed over the second half, sampled every 0.05 s
  for (double t = 0.05; t < t_end + 1e-9; t += 0.05) {
    advance<3>(solver, t);
    if (t > 0.5 * t_end) v_late = std::max(v_late, max_speed(solver.P));
  }
  const double rho0 = s.material.density, expected = rho0 * g * height;
  const double pb = base_pressure<3>(solver, width, dx, rho0);
  std::printf("3D no-slip box: max speed over [1, 2] s %.4f m/s, base pressure %.4f rho g H\n",
              v_late, pb / expected);
  EXPECT_LT(v_late, 2e-2);
  EXPECT_NEAR(pb, expected, 0.025 * expected);
  EXPECT_EQ(total_mass(solver.P), m0);
  EXPECT_LT((centre_of_mass<3>(solver) - c0).norm(), 0.15 * dx);
}
TEST(Hydrostatic, Column2DNoDriftOver10s) { check_column<2>(0.1, 0.2, 0.01, 10.0); }

namespace {
Scene incline(double angle_deg) {
  Scene s;
  s.name = "incline";
  s.run.dimension = 2;
  s.resolution.dx = 0.005;
  s.material.friction_angle = 27.5;
  s.gravity.angle = angle_deg;
  s.tank.length = 0.1;
  s.tank.height = 0.2;
  s.tank.periodic_x = true;
  s.tank.floor = WallKind::no_slip;
  s.blocks.push_back({{0, 0, 0}, {0.1, 0, 0.05}, {0, 0, 0}});
  return s;
}

template <class S>
double mean_velocity_x(const S& solver) {
  double v = 0.0;
  for (std::size_t i = 0; i < solver.P.n_material; ++i) v += solver.P.v_n[i][0];
  return v / solver.P.n_material;
}

// The layer's mean downslope acceleration between t0 and t1.
double layer_acceleration(const Scene& s, double t0, double t1) {
  auto solver = granular_solver<2>(s);
  advance<2>(solver, t0);
  const double v0 = mean_velocity_x(solver), time0 = solver.time();
  advance<2>(solver, t1);
  return (mean_velocity_x(solver) - v0) / (solver.time() - time0);
}

double radians(double deg) { return deg * std::numbers::pi / 180.0; }

// The stress part of Eq. 8 between particles i and k, as ForcePass sums it: the force on i.
template <int D, class S>
Vec<D> stress_force(const S& solver, std::size_t i, std::size_t k) {
  const auto& P = solver.P;
  const Vec<D> xij = P.x[i] - P.x[k];
  if (xij.norm() >= solver.kernel().support()) return Vec<D>::Zero();
  const Mat<D> sr = P.sigma[i] / (P.rho[i] * P.rho[i]) + P.sigma[k] / (P.rho[k] * P.rho[k]);
  return P.mass[i] * P.mass[k] * sr * solver.kernel().grad(xij);
}
}  // namespace

TEST(Incline, HoldsBelowFrictionAngle) {
  auto solver = granular_solver<2>(incline(20.0));
  advance<2>(solver, 1.0);
  EXPECT_LT(max_speed(solver.P), 1e-2);
}

// The flume's case: its 26 deg slope is below the sand's 27.5 deg, so a thin layer left on it
// must stay. At dx = 10 mm, 4 and 8 particles deep, it slides at 0.29 and 0.075 m/s after 2 s
// when the wall's shear stress is the plain Shepard average of the material's, short of the
// basal value by rho g sin(theta) d (WallStressPass in passes.hpp). With the tangential
// balance extrapolated: 1.8 and 6.7 mm/s, the chatter of Eq. 20 at rest, not a slide.
TEST(Incline, ThinLayerHoldsOnTheFlumeSlope) {
  for (const double depth : {0.04, 0.08}) {
    Scene s = incline(26.0);
    s.resolution.dx = 0.01;
    s.tank.length = 0.2;
    s.blocks[0].max = {0.2, 0, depth};
    auto solver = granular_solver<2>(s);
    advance<2>(solver, 2.0);
    EXPECT_LT(max_speed(solver.P), 1e-2) << depth << " m deep";
  }
}

TEST(Incline, AcceleratesAboveFrictionAngle) {
  const double theta = radians(35.0), phi = radians(27.5);
  const double expected = g * (std::sin(theta) - std::cos(theta) * std::tan(phi));
  const double a = layer_acceleration(incline(35.0), 0.2, 0.5);
  std::printf("incline 35 deg: mean acceleration %.3f m/s2, g(sin - cos tan phi) = %.3f\n", a, expected);
  EXPECT_NEAR(a, expected, 0.25 * expected);
}

// The experiment's sand slid on the flume base at mu = 0.40 (21.8 deg), below both the 26 deg
// slope and its internal friction of 27.5 deg: on a Coulomb floor the layer slides as a block
// at g (sin theta - mu cos theta).
TEST(Incline, SlidesOnCoulombFloor) {
  Scene s = incline(26.0);
  s.tank.floor = WallKind::coulomb;
  s.tank.floor_friction_angle = 21.8;
  const double theta = radians(26.0), mu = std::tan(radians(21.8));
  const double expected = g * (std::sin(theta) - mu * std::cos(theta));
  const double a = layer_acceleration(s, 0.1, 0.4);
  std::printf("Coulomb floor at 26 deg: mean acceleration %.3f m/s2, g(sin - mu cos) = %.3f\n", a, expected);
  // 0.774 against 0.774; 0.810 without the friction of the images' viscous push, and 0.67 with
  // the friction as a force on the first layer (before CoulombTraction): that layer stuck and
  // the rest slid over it.
  EXPECT_NEAR(a, expected, 0.05 * expected);
}

// The flume on a Coulomb floor: a small triangular heap released on the 26 deg slope, clear
// of the container's back wall, so that gravity and the floor are the only external forces.
// The floor's friction is at most mu times its normal force, so the centre of mass
// accelerates along the slope at least at
//   a_x = g sin(theta) - mu (g cos(theta) + a_n),
// with a_n its acceleration normal to the bed (the heap's collapse), and at exactly that where
// the whole base slides (it does here: 181 of 182 base particles slip forward at 0.15 s). The
// no-slip floor shears the first layer at the sand's tan(27.5 deg) and brakes harder.
// The images' own forces (Eq. 8 between the material and the floor's images, summed at
// t = 0.25 s) pull along the floor with mu times their push off it: 0.384 for 0.40. The
// artificial viscosity between the material and the images (Eq. 10, the heap settling onto
// the floor) carries 9% of the heap's weight at 0.25 s; with its friction as well the floor's
// friction over 0.1-0.4 s is 0.380 of its normal force, 5% below mu (most of it the images'
// 0.384). The heap's acceleration is the small difference of gravity's 4.30 m/s2 along the
// slope and that friction's 3.46, so it reads 0.84 m/s2 against Coulomb's 0.66 (+28%; 1.09
// without the viscous part). Held: the floor's friction coefficient, (g sin(theta) - a_x) /
// (g cos(theta) + a_n), no more than mu and no more than 7% below it.
TEST(FlumeFloor, ACoulombFloorBrakesTheFlowAsCoulombsLawAllows) {
  const std::string text = R"(
[run]
dimension = 2
end_time = 0.4
[resolution]
dx = 0.005
[flume]
slope = 26.0
length = 2.0
width = 0.2
runout_length = 0.5
floor = "coulomb"
floor_friction_angle = 21.8
[container]
length = 0.3
height = 0.2
volume = 0.002
)";
  const double theta = radians(26.0), mu = std::tan(radians(21.8));
  auto accelerations = [&](const std::vector<std::string>& set) {
    const Scene s = parse_scene(text, set, "coulomb-flume.toml");
    FlumeLayout<2> layout;
    auto solver = make_solver<2>(build_flume<2>(s, layout), granular_rheology(s));
    double heap_back = 0.0;  // the heap's tail stays clear of the back wall at -0.3 m
    for (std::size_t i = 0; i < solver.P.n_material; ++i) heap_back = std::min(heap_back, solver.P.x[i][0]);
    EXPECT_GT(heap_back, -0.25);
    const std::size_t n = solver.P.n_material;
    auto mean_v = [&]() {
      Vec<2> v = Vec<2>::Zero();
      for (std::size_t i = 0; i < n; ++i) v += solver.P.v_n[i];
      return Vec<2>(v / n);  // equal masses
    };
    advance<2>(solver, 0.1);
    const Vec<2> v0 = mean_v();
    const double t0 = solver.time();
    advance<2>(solver, 0.25);
    if (s.flume.floor == WallKind::coulomb) {
      // The force of Eq. 8 from the images on the material.
      Vec<2> F = Vec<2>::Zero();
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t k = solver.P.n_owned(); k < solver.P.x.size(); ++k) F += stress_force<2>(solver, i, k);
      std::printf("images on the heap at 0.25 s: %.3f N/m along the floor, %.3f N/m off it: %.3f\n", F[0], F[1],
                  -F[0] / F[1]);
      EXPECT_GT(F[1], 0.0);
      EXPECT_NEAR(-F[0] / F[1], mu, 0.05 * mu);
    }
    advance<2>(solver, 0.4);
    EXPECT_EQ(solver.P.n_material, n);
    return Vec<2>((mean_v() - v0) / (solver.time() - t0));
  };
  const Vec<2> a = accelerations({});
  const double law = g * std::sin(theta) - mu * (g * std::cos(theta) + a[1]);
  const double mu_floor = (g * std::sin(theta) - a[0]) / (g * std::cos(theta) + a[1]);
  const Vec<2> a_noslip = accelerations({"flume.floor=no-slip"});
  std::printf("Coulomb flume floor: a_x %.3f m/s2 (a_n %.3f), Coulomb's law %.3f; friction %.3f of the normal "
              "force for mu = %.3f; no-slip floor a_x %.3f\n",
              a[0], a[1], law, mu_floor, mu, a_noslip[0]);
  EXPECT_LT(mu_floor, 1.01 * mu);        // no more friction than mu N
  EXPECT_GT(mu_floor, 0.93 * mu);        // and not much less
  EXPECT_LT(a_noslip[0], 0.7 * law);     // the no-slip floor holds more
  EXPECT_GT(a[0] - a_noslip[0], 0.3);    // m/s2: the floor's friction is what differs
}

// Coulomb side walls: in a 3D heap released between them, the images of a side wall (not
// those across its edge with the floor) pull the material along the wall with mu_w times
// their push off it, as the floor's do. Over the pairs of particles that slide along x (the
// friction of particles sliding in other directions does not add up to mu_w in magnitude)
// and that face each other across the wall, within 18 deg of its normal: a pair at a slant
// adds the pressure's share along the wall, which cancels only in a uniform layer (at 0.3 s,
// measured: 0.578 within 18 deg, 0.594 within 37 deg, 0.631 within 60 deg, 0.670 over all).
TEST(FlumeWalls, CoulombSideWallsPullWithMuTimesTheirPush) {
  const std::string text = R"(
[run]
end_time = 0.3
[resolution]
dx = 0.01
[flume]
slope = 26.0
length = 2.0
width = 0.1
runout_length = 0.5
floor = "coulomb"
floor_friction_angle = 21.8
walls = "coulomb"
wall_friction_angle = 30.0
[container]
length = 0.3
height = 0.2
volume = 0.001
)";
  const Scene s = parse_scene(text, {}, "coulomb-walls.toml");
  FlumeLayout<3> layout;
  auto solver = make_solver<3>(build_flume<3>(s, layout), granular_rheology(s));
  advance<3>(solver, 0.3);
  const auto& P = solver.P;
  auto along_x = [&](std::size_t i) { return std::hypot(P.v[i][1], P.v[i][2]) < 0.3 * P.v[i][0]; };
  Vec<3> F[2] = {Vec<3>::Zero(), Vec<3>::Zero()};  // from the images of the walls y = 0 and y = W
  int pairs = 0;
  for (std::size_t i = 0; i < P.n_material; ++i)
    for (std::size_t k = P.n_owned(); k < P.images_end(); ++k) {
      const Vec<3>& xk = P.x[k];
      if (xk[2] < 0.0 || xk[0] < -0.3 || (xk[1] > 0.0 && xk[1] < 0.1)) continue;
      if (!along_x(i) || !along_x(P.ghost_source[k - P.n_owned()])) continue;
      const Vec<3> xik = P.x[i] - xk;
      if (xik.norm() >= solver.kernel().support() || std::abs(xik[1]) < 0.95 * xik.norm()) continue;
      F[xk[1] < 0.0 ? 0 : 1] += stress_force<3>(solver, i, k);
      ++pairs;
    }
  EXPECT_GT(pairs, 200);
  const double mu = std::tan(radians(30.0));
  for (int w = 0; w < 2; ++w) {
    const double push = w == 0 ? F[w][1] : -F[w][1];
    const double pull = std::hypot(F[w][0], F[w][2]);
    std::printf("wall %d images at 0.3 s: push %.3f N, pull %.3f N along it: %.3f (mu_w %.3f)\n", w, push,
                pull, pull / push, mu);
    EXPECT_GT(push, 0.0);
    EXPECT_NEAR(pull / push, mu, 0.03 * mu);
    EXPECT_LT(F[w][0], 0.0);  // against the downslope slide
  }
}

// An open wall removes and counts what leaves; the mass balance closes exactly.
TEST(HardCases, OpenWallRemovesAndCounts) {
  Scene s = sph::testing::granular_column(2, 0.3, 0.05, 0.01, 0.3);
  s.tank.walls = WallKind::open;
  s.blocks[0] = {{0.1, 0, 0}, {0.2, 0, 0.05}, {3.0, 0, 0}};
  const RunResult r = run_scene(s, {});
  ASSERT_EQ(r.exit_code, 0) << r.message;
  EXPECT_GT(r.number("particles_removed"), 0);
  EXPECT_DOUBLE_EQ(r.number("mass_final_kg") + r.number("mass_removed_kg"), r.number("mass_initial_kg"));
  EXPECT_NEAR(r.number("mass_removed_kg"), r.number("particles_removed") * 1680.0 * 1e-4, 1e-9);
  // What left carried its energy out; it is not dissipation (Eq. 38). Each removed particle
  // left moving (the block slid at 3 m/s; it keeps more than 1 m/s to the wall) no higher
  // than the block's top, with no more than it started with.
  const double m_out = r.number("mass_removed_kg"), out = r.number("energy.removed_j");
  EXPECT_GT(out, m_out * 0.5 * 1.0 * 1.0);
  EXPECT_LT(out, m_out * (0.5 * 3.0 * 3.0 + 9.81 * 0.05));
  EXPECT_GE(r.number("energy.dissipated_final_j"), 0.0);
  const double e0 = r.number("energy.kinetic_initial_j") + r.number("energy.potential_initial_j");
  EXPECT_NEAR(r.number("energy.kinetic_final_j") + r.number("energy.potential_final_j") +
                  r.number("energy.dissipated_final_j") + out, e0, 1e-9 * e0);
}

namespace {
struct Collapse {
  RunResult r;
  double runout;  // (L_inf - L0) / L0
};
Collapse collapse(double aspect, double dx, double phi, double cohesion = 0.0) {
  const double L0 = 0.2;
  Scene s = sph::testing::column_collapse(aspect, L0, dx, phi, 3.0);
  s.material.cohesion = cohesion;
  RunResult r = run_scene(s, {});
  const double runout = r.exit_code == 0 ? (r.number("front_position_m") - L0) / L0 : NAN;
  return {std::move(r), runout};
}
}  // namespace

// (L_inf - L0)/L0 for a = 0.5 lies between 1.0a and 2.2a: the band spans Lube 2005 (1.2a),
// Lajeunesse 2005 (1.8a) and the mu(I) continuum result of Lagree 2011 (2.2a).
TEST(ColumnCollapse, AspectHalfRunoutInBand) {
  const double a = 0.5;
  const Collapse c = collapse(a, 0.005, 30.0);
  ASSERT_EQ(c.r.exit_code, 0) << c.r.message;
  std::printf("collapse a = 0.5: (Linf - L0)/L0 = %.3f = %.2f a\n", c.runout, c.runout / a);
  EXPECT_EQ(c.r.end_reason, "at_rest");
  EXPECT_GE(c.runout, 1.0 * a);
  EXPECT_LE(c.runout, 2.2 * a);
  EXPECT_DOUBLE_EQ(c.r.number("mass_final_kg"), c.r.number("mass_initial_kg"));
}

// For a = 2 Lube's fit is 1.9 a^(2/3) and Lajeunesse's 1.8a.
TEST(ColumnCollapse, AspectTwoComesToRest) {
  const double a = 2.0;
  const Collapse c = collapse(a, 0.01, 30.0);
  ASSERT_EQ(c.r.exit_code, 0) << c.r.message;
  std::printf("collapse a = 2: (Linf - L0)/L0 = %.3f = %.2f a\n", c.runout, c.runout / a);
  EXPECT_EQ(c.r.end_reason, "at_rest");
  EXPECT_GE(c.runout, 0.8 * 1.9 * std::pow(a, 2.0 / 3.0));
  EXPECT_LE(c.runout, 2.2 * a);
}

namespace {
void expect_sound(const RunResult& r, double dx) {
  ASSERT_EQ(r.exit_code, 0) << r.message;
  EXPECT_DOUBLE_EQ(r.number("mass_final_kg"), r.number("mass_initial_kg"));
  EXPECT_EQ(r.number("particles_removed"), 0);
  EXPECT_LT(r.number("max_wall_penetration_m"), 0.25 * dx);
  for (double e : r.series.kinetic_energy) ASSERT_TRUE(std::isfinite(e));
}
}  // namespace

// A block hits a no-slip wall at 6 m/s (Froude 6): stable, and the total energy never rises
// above its initial value by more than 1%.
TEST(HardCases, FastImpactOnNoSlipWall) {
  Scene s = sph::testing::granular_column(2, 0.4, 0.1, 0.005, 0.3);
  s.tank.height = 2.0;  // the splash climbs the wall
  s.blocks[0] = {{0.1, 0, 0}, {0.2, 0, 0.1}, {-6.0, 0, 0}};
  s.run.output_interval = 0.002;
  const RunResult r = run_scene(s, {});
  expect_sound(r, 0.005);
  const double e0 = r.series.kinetic_energy[0] + r.series.potential_energy[0];
  for (std::size_t k = 0; k < r.series.time.size(); ++k)
    ASSERT_LE(r.series.kinetic_energy[k] + r.series.potential_energy[k], 1.01 * e0) << "t = " << r.series.time[k];
  EXPECT_LT(r.series.kinetic_energy.back(), 0.05 * r.series.kinetic_energy[0]);
}

// A low pile on an open floor held for 10 s.
TEST(HardCases, StaticPileTenSeconds) {
  Scene s = sph::testing::granular_column(2, 0.6, 0.04, 0.01, 10.0);
  s.blocks[0] = {{0.15, 0, 0}, {0.45, 0, 0.04}, {0, 0, 0}};
  s.run.output_interval = 0.1;
  const RunResult r = run_scene(s, {});
  expect_sound(r, 0.01);
  EXPECT_LT(r.series.max_speed.back(), 1e-2);
}

TEST(HardCases, ExtremeFrictionAngles) {
  const Collapse steep = collapse(0.5, 0.01, 45.0), low = collapse(0.5, 0.01, 10.0);
  expect_sound(steep.r, 0.01);
  expect_sound(low.r, 0.01);
  std::printf("collapse a = 0.5: run-out %.3f at phi 45, %.3f at phi 10\n", steep.runout, low.runout);
  EXPECT_GT(low.runout, 2.0 * steep.runout);
}

TEST(HardCases, Cohesion1kPa) {
  const Collapse cohesive = collapse(0.5, 0.01, 30.0, 1000.0), loose = collapse(0.5, 0.01, 30.0);
  expect_sound(cohesive.r, 0.01);
  std::printf("collapse a = 0.5: run-out %.3f with 1 kPa cohesion, %.3f without\n", cohesive.runout, loose.runout);
  EXPECT_LT(cohesive.runout, loose.runout);
}
