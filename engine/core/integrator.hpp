#pragma once
// Leap-frog integration, Eqs. 22-26, with Eq. 26 in its second-order form
// x_{n+1} = x_n + dt v_{n+1/2} (as printed, with v_n, it is first order). With a_{n-1} the
// rate of the previous step:
//   x_{n+1/2} = x_n + dt/2 v_n,  v_{n+1/2} = v_n + dt/2 a_{n-1},  rho_{n+1/2} likewise;
//   rates a_n evaluated at the mid-increment state;
//   v_{n+1} = v_n + dt a_n,  rho_{n+1} = rho_n + dt (Drho/Dt)_n,  x_{n+1} = x_n + dt v_{n+1/2}.
// Evaluating the rates at x_n instead (the paper's order) leaves the scheme first order in v;
// tests/unit/test_integrator.cpp measures both orders.
namespace sph {

struct LeapFrog {
  template <class T>
  static T half(const T& y_n, const T& rate, double dt) { return y_n + (0.5 * dt) * rate; }
  template <class T>
  static void full(T& y_n, const T& rate, double dt) { y_n += dt * rate; }
};

}  // namespace sph
