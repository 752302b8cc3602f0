// Wendland C2 kernel (Eq. 4, corrected: docs/theory/scheme.md): normalisation, compact support,
// gradient sign and value, alpha_d, and the neighbour count at h = 1.75 dx.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/kernel.hpp"
#include "core_test_util.hpp"

namespace {

using sph::Vec;
using sph::WendlandC2;
constexpr double pi = std::numbers::pi;

// Composite Simpson rule of f on [a, b] with n (even) intervals.
template <class F>
double simpson(F&& f, double a, double b, int n) {
  const double hs = (b - a) / n;
  double s = f(a) + f(b);
  for (int k = 1; k < n; ++k) s += (k % 2 ? 4.0 : 2.0) * f(a + k * hs);
  return s * hs / 3.0;
}

TEST(KernelWendlandC2, AlphaMatchesErrata) {
  for (double h : {0.0175, 1.0, 4.375e-3}) {
    const WendlandC2<2> k2(h);
    const WendlandC2<3> k3(h);
    EXPECT_NEAR(k2.alpha, 7.0 / (4.0 * pi * h * h), 1e-14 * k2.alpha);
    EXPECT_NEAR(k3.alpha, 21.0 / (16.0 * pi * h * h * h), 1e-14 * k3.alpha);
    // W(0) = alpha_d (q = 0: (1 - 0)^4 (0 + 1)).
    EXPECT_DOUBLE_EQ(k2.W(0.0), k2.alpha);
    EXPECT_DOUBLE_EQ(k3.W(0.0), k3.alpha);
    EXPECT_DOUBLE_EQ(k2.support(), 2.0 * h);
  }
}

TEST(KernelWendlandC2, ValueMatchesFormula) {
  const double h = 0.7;
  const WendlandC2<3> k(h);
  for (double q : {0.1, 0.5, 1.0, 1.3, 1.9}) {
    const double expected = k.alpha * std::pow(1.0 - 0.5 * q, 4) * (2.0 * q + 1.0);
    EXPECT_NEAR(k.W(q * h), expected, 1e-14 * k.alpha) << "q = " << q;
  }
}

TEST(KernelWendlandC2, RadialIntegralIsOne) {
  for (double h : {0.0175, 1.0}) {
    const WendlandC2<2> k2(h);
    const WendlandC2<3> k3(h);
    const double i2 = simpson([&](double r) { return 2.0 * pi * r * k2.W(r); }, 0.0, 2.0 * h, 2000);
    const double i3 = simpson([&](double r) { return 4.0 * pi * r * r * k3.W(r); }, 0.0, 2.0 * h, 2000);
    EXPECT_NEAR(i2, 1.0, 1e-10) << "h = " << h;
    EXPECT_NEAR(i3, 1.0, 1e-10) << "h = " << h;
  }
}

// The same normalisation as a Cartesian quadrature: sum_k W(|x_k|) dx^D on a fine grid.
TEST(KernelWendlandC2, GridQuadratureIsOne) {
  const double h = 1.0;
  {
    const WendlandC2<2> k(h);
    const double d = h / 40.0;
    const int n = static_cast<int>(std::ceil(2.0 * h / d)) + 1;
    double s = 0.0;
    for (int a = -n; a <= n; ++a)
      for (int b = -n; b <= n; ++b) s += k.W(std::hypot(a * d, b * d));
    EXPECT_NEAR(s * d * d, 1.0, 1e-6);
  }
  {
    const WendlandC2<3> k(h);
    const double d = h / 24.0;
    const int n = static_cast<int>(std::ceil(2.0 * h / d)) + 1;
    double s = 0.0;
    for (int a = -n; a <= n; ++a)
      for (int b = -n; b <= n; ++b)
        for (int c = -n; c <= n; ++c) s += k.W(std::sqrt(double(a * a + b * b + c * c)) * d);
    EXPECT_NEAR(s * d * d * d, 1.0, 1e-6);
  }
}

TEST(KernelWendlandC2, CompactSupportAndContinuityAt2h) {
  const double h = 0.3;
  const WendlandC2<3> k(h);
  EXPECT_EQ(k.W(2.0 * h), 0.0);
  EXPECT_EQ(k.F(2.0 * h), 0.0);
  EXPECT_EQ(k.W(2.5 * h), 0.0);
  EXPECT_EQ(k.F(3.0 * h), 0.0);
  // Continuous (C2) at the edge: W ~ (1 - q/2)^4, F ~ (1 - q/2)^3 just inside.
  const double eps = 1e-4;
  const double r = 2.0 * h * (1.0 - eps);
  EXPECT_GT(k.W(r), 0.0);
  EXPECT_LT(k.W(r), 1e-14 * k.W(0.0));
  EXPECT_LT(std::abs(k.F(r)), 1e-10 * std::abs(k.F(0.0)));
  // And monotonically decreasing on (0, 2h).
  double prev = k.W(0.0);
  for (int s = 1; s < 200; ++s) {
    const double w = k.W(s * 2.0 * h / 200.0);
    EXPECT_LT(w, prev);
    prev = w;
  }
}

TEST(KernelWendlandC2, GradientPointsTowardsNeighbour) {
  const double h = 0.5;
  const WendlandC2<3> k(h);
  for (double q = 0.05; q < 2.0; q += 0.05) EXPECT_LT(k.F(q * h), 0.0) << "q = " << q;
  // grad_i W_ij = x_ij F(r): antiparallel to x_ij = x_i - x_j, i.e. it points from i to j.
  const Vec<3> xi(0.1, 0.2, 0.3), xj(0.4, -0.1, 0.5);
  const Vec<3> xij = xi - xj;
  const Vec<3> g = k.grad(xij);
  EXPECT_LT(g.dot(xij), 0.0);
  EXPECT_NEAR(g.normalized().dot(-xij.normalized()), 1.0, 1e-14);
  EXPECT_NEAR((g - xij * k.F(xij.norm())).norm(), 0.0, 1e-15 * g.norm());
  // Antisymmetric: grad_j W_ji = -grad_i W_ij.
  EXPECT_NEAR((k.grad(xj - xi) + g).norm(), 0.0, 1e-15 * g.norm());
}

TEST(KernelWendlandC2, FIsFiniteDifferenceDerivativeOverR) {
  for (double h : {0.0175, 1.0}) {
    const WendlandC2<2> k2(h);
    const WendlandC2<3> k3(h);
    for (double q = 0.05; q < 1.99; q += 0.0731) {
      const double r = q * h, e = 1e-5 * h;
      const double fd2 = (k2.W(r + e) - k2.W(r - e)) / (2.0 * e) / r;
      const double fd3 = (k3.W(r + e) - k3.W(r - e)) / (2.0 * e) / r;
      EXPECT_NEAR(k2.F(r), fd2, 1e-7 * std::abs(k2.F(0.0))) << "q = " << q;
      EXPECT_NEAR(k3.F(r), fd3, 1e-7 * std::abs(k3.F(0.0))) << "q = " << q;
      EXPECT_NEAR(k3.F(r) / fd3, 1.0, 1e-5) << "q = " << q;
    }
  }
}

// Lattice points (other than the centre) strictly inside the support 2h = 3.5 dx.
template <int D>
int lattice_neighbours(double h_over_dx) {
  const int n = static_cast<int>(std::ceil(2.0 * h_over_dx)) + 1;
  const double r2 = 4.0 * h_over_dx * h_over_dx;
  int c = 0;
  if constexpr (D == 2) {
    for (int a = -n; a <= n; ++a)
      for (int b = -n; b <= n; ++b) c += (a * a + b * b) > 0 && (a * a + b * b) < r2;
  } else {
    for (int a = -n; a <= n; ++a)
      for (int b = -n; b <= n; ++b)
        for (int d = -n; d <= n; ++d) {
          const int s = a * a + b * b + d * d;
          c += s > 0 && s < r2;
        }
  }
  return c;
}

TEST(KernelWendlandC2, LatticeNeighbourCountAtH175) {
  // About 38 neighbours in 2D and about 180 in 3D with h = 1.75 dx.
  const int n2 = lattice_neighbours<2>(1.75);
  const int n3 = lattice_neighbours<3>(1.75);
  EXPECT_EQ(n2, 36);   // pi 3.5^2 - 1 = 37.5: the circle r < 3.5 holds 36 points
  EXPECT_EQ(n3, 178);  // 4/3 pi 3.5^3 - 1 = 178.6
  EXPECT_NEAR(n2, 38, 3);
  EXPECT_NEAR(n3, 180, 5);

  // The neighbour list of an interior lattice particle holds exactly these.
  const double dx = 0.01;
  {
    auto x = sph::test::lattice<2>(11, dx);
    auto P = sph::test::make_particles<2>(x, dx, [](const Vec<2>&) { return 1.0; },
                                          [](const Vec<2>&) { return Vec<2>::Zero(); });
    const std::size_t c = sph::test::lattice_index<2>(11, {5, 5});
    const auto nl = sph::test::neighbours_of(P, 3.5 * dx, c, c + 1);
    EXPECT_EQ(nl.count(c), static_cast<std::size_t>(n2));
  }
  {
    auto x = sph::test::lattice<3>(11, dx);
    auto P = sph::test::make_particles<3>(x, dx, [](const Vec<3>&) { return 1.0; },
                                          [](const Vec<3>&) { return Vec<3>::Zero(); });
    const std::size_t c = sph::test::lattice_index<3>(11, {5, 5, 5});
    const auto nl = sph::test::neighbours_of(P, 3.5 * dx, c, c + 1);
    EXPECT_EQ(nl.count(c), static_cast<std::size_t>(n3));
  }
}

// Shepard sum sum_j V_j W_ij (the W~ of Eq. 33) on an interior lattice particle is close to 1
// at h = 1.75 dx, which is what the 0.8 shifting threshold presumes.
TEST(KernelWendlandC2, LatticeKernelSumCloseToOne) {
  const double dx = 1.0, h = 1.75 * dx;
  const WendlandC2<2> k2(h);
  const WendlandC2<3> k3(h);
  double s2 = 0.0, s3 = 0.0;
  for (int a = -4; a <= 4; ++a)
    for (int b = -4; b <= 4; ++b) {
      s2 += k2.W(std::hypot(a, b));
      for (int c = -4; c <= 4; ++c) s3 += k3.W(std::sqrt(double(a * a + b * b + c * c)));
    }
  EXPECT_NEAR(s2, 1.0, 0.01);
  EXPECT_NEAR(s3, 1.0, 0.01);
}

}  // namespace
