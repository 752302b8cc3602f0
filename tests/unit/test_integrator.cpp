// Leap-frog (integrator.hpp, Eqs. 22-26 with the correction of Eq. 26, docs/theory/scheme.md), driven in the
// order Solver::step uses:
//   predict_half_step:  x_half = half(x_n, v_n),  v_half = half(v_n, a_prev)
//   compute_rates:      a = f(x_half)              (rates at the mid-increment)
//   update_full_step:   full(v_n, a),  full(x_n, v_half)
// On x'' = -x this is second order. Evaluating the rate at x_n instead (the paper's printed
// order) is first order, which the contrast test documents.
#include <gtest/gtest.h>

#include <cmath>

#include "core/integrator.hpp"
#include "core/particles.hpp"
#include "core/rheology.hpp"
#include "core/solver.hpp"
#include "core_test_util.hpp"

namespace {

using sph::LeapFrog;

enum class RateAt { mid_increment, step_start };

// Integrates x'' = -x, x(0) = 1, v(0) = 0 to t_end; returns the error in (x, v) at t_end.
// a_prev starts at 0, as the solver's dv does (resize_material_state zeroes it).
std::pair<double, double> oscillator_error(double dt, double t_end, RateAt where) {
  double x_n = 1.0, v_n = 0.0, a_prev = 0.0;
  const int steps = static_cast<int>(std::lround(t_end / dt));
  for (int s = 0; s < steps; ++s) {
    const double x = LeapFrog::half(x_n, v_n, dt);      // x at the mid-increment
    const double v = LeapFrog::half(v_n, a_prev, dt);   // v_{n+1/2} with the last rate
    const double a = where == RateAt::mid_increment ? -x : -x_n;
    LeapFrog::full(v_n, a, dt);
    LeapFrog::full(x_n, v, dt);
    a_prev = a;
  }
  const double t = steps * dt;
  return {std::abs(x_n - std::cos(t)), std::abs(v_n + std::sin(t))};
}

TEST(LeapFrogSteps, HalfAndFull) {
  EXPECT_DOUBLE_EQ(LeapFrog::half(1.0, 4.0, 0.1), 1.2);
  double y = 1.0;
  LeapFrog::full(y, 4.0, 0.1);
  EXPECT_DOUBLE_EQ(y, 1.4);
  const sph::Vec<3> v = LeapFrog::half(sph::Vec<3>(1, 2, 3), sph::Vec<3>(2, 0, -2), 0.5);
  EXPECT_EQ(v, sph::Vec<3>(1.5, 2.0, 2.5));
}

TEST(LeapFrogOscillator, SolverOrderIsSecondOrder) {
  const double t_end = 2.0;
  const auto [ex1, ev1] = oscillator_error(0.02, t_end, RateAt::mid_increment);
  const auto [ex2, ev2] = oscillator_error(0.01, t_end, RateAt::mid_increment);
  const auto [ex3, ev3] = oscillator_error(0.005, t_end, RateAt::mid_increment);
  const double order_x = std::log2(ex2 / ex3), order_v = std::log2(ev2 / ev3);
  EXPECT_NEAR(std::log2(ex1 / ex2), 2.0, 0.1);
  EXPECT_NEAR(order_x, 2.0, 0.1);
  EXPECT_NEAR(std::log2(ev1 / ev2), 2.0, 0.1);
  EXPECT_NEAR(order_v, 2.0, 0.1);
  EXPECT_LT(ex2, 1e-3);
}

TEST(LeapFrogOscillator, RateAtStepStartIsFirstOrder) {
  const double t_end = 2.0;
  const auto [ex1, ev1] = oscillator_error(0.01, t_end, RateAt::step_start);
  const auto [ex2, ev2] = oscillator_error(0.005, t_end, RateAt::step_start);
  const auto [ex3, ev3] = oscillator_error(0.0025, t_end, RateAt::step_start);
  EXPECT_NEAR(std::log2(ev1 / ev2), 1.0, 0.1);
  EXPECT_NEAR(std::log2(ev2 / ev3), 1.0, 0.1);
  // Both errors are far larger than with the solver's order at the same dt.
  const auto [mx, mv] = oscillator_error(0.005, t_end, RateAt::mid_increment);
  EXPECT_GT(ev2, 10.0 * mv);
  (void)ex1; (void)ex3; (void)mx;
  EXPECT_GT(ex2, 3.0 * mx);
}

// The solver itself, on one free particle under gravity (no neighbours, no planes): with
// x_{n+1} = x_n + dt v_{n+1/2} the positions are exact up to the -g dt^2/2 of the first step
// (whose v_{1/2} uses the zero initial rate), velocities exact. The printed Eq. 26
// (x_n + dt v_n) would be off by g t dt / 2, growing with t.
TEST(LeapFrogSolver, FreeFallUsesHalfStepVelocity) {
  sph::Particles<2> P;
  P.resize_all(1);
  P.n_material = 1;
  P.x[0] = sph::Vec<2>(0.1, 2.0);
  P.v[0] = sph::Vec<2>(0.5, 1.0);
  P.rho[0] = 1000.0;
  P.mass[0] = 1000.0 * 1e-4;
  sph::SolverParameters par;
  par.dx = 0.01;
  par.h = 0.0175;
  par.dt = 4e-3;
  par.rho0 = 1000.0;
  par.shifting = false;
  const sph::Vec<2> g(0.0, -9.81);
  sph::Solver<2, sph::Newtonian> solver(P, par, sph::Newtonian{0.0}, g);
  const int steps = 60;
  {
    const sph::test::SerialRegion serial;  // one particle
    for (int s = 0; s < steps; ++s) ASSERT_FALSE(solver.step().has_value());
  }
  const double t = steps * par.dt;
  const sph::Vec<2> x_exact = sph::Vec<2>(0.1, 2.0) + t * sph::Vec<2>(0.5, 1.0) + 0.5 * t * t * g;
  const sph::Vec<2> v_exact = sph::Vec<2>(0.5, 1.0) + t * g;
  const sph::Vec<2> first_step = 0.5 * par.dt * par.dt * g;
  EXPECT_NEAR(solver.time(), t, 1e-12);
  EXPECT_LT((solver.P.v_n[0] - v_exact).norm(), 1e-11);
  EXPECT_LT((solver.P.x_n[0] - (x_exact - first_step)).norm(), 1e-11);
  // The alternative orders are ruled out by a margin of g t dt / 2 ~ 5e-3 m.
  EXPECT_GT(0.5 * g.norm() * t * par.dt, 1e5 * 1e-11);
  EXPECT_DOUBLE_EQ(solver.P.rho_n[0], 1000.0);
}

}  // namespace
