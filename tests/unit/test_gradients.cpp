// Renormalised gradients (Eqs. 12-13, GradientPass in passes.hpp): linear density and velocity
// fields are reproduced exactly wherever the renormalisation matrix is invertible, on perfect
// and jittered lattices, in 2D and 3D, including particles at a free surface; and the
// fallback to the identity for a badly conditioned matrix.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core_test_util.hpp"

namespace {

using namespace sph;
using sph::test::lattice;
using sph::test::make_particles;
using sph::test::neighbours_of;
using sph::test::run_gradient_pass;

// Smallest eigenvalue of M_i = sum_j V_j x_ji (x) grad_i W_ij, computed here independently.
template <int D>
double min_eigenvalue_of_M(const Particles<D>& P, const NeighbourList& nl, const WendlandC2<D>& k,
                           std::size_t i) {
  Mat<D> M = Mat<D>::Zero();
  for (const auto* it = nl.begin(i); it != nl.end(i); ++it) {
    const Vec<D> xji = P.x[*it] - P.x[i];
    M += (P.mass[*it] / P.rho[*it]) * xji * k.grad(-xji).transpose();
  }
  Eigen::SelfAdjointEigenSolver<Mat<D>> es(0.5 * (M + M.transpose()));
  return es.eigenvalues().minCoeff();
}

template <int D>
struct LinearFields {
  double rho0 = 1680.0;
  Vec<D> a;  // density gradient
  Mat<D> A;  // velocity gradient, A_ab = dv_a/dx_b
  Vec<D> b;  // velocity offset
  LinearFields() {
    for (int k = 0; k < D; ++k) a[k] = 37.0 * (k + 1) * (k % 2 ? -1.0 : 1.0);  // kg/m^4
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < D; ++c) A(r, c) = 0.3 * (r + 1) - 0.7 * c + 0.11 * r * c;
    for (int k = 0; k < D; ++k) b[k] = 0.5 - 0.25 * k;
  }
  double rho(const Vec<D>& x) const { return rho0 + a.dot(x); }
  Vec<D> v(const Vec<D>& x) const { return A * x + b; }
};

// Runs GradientPass on an n^D lattice of spacing dx (jittered by `jitter` dx) carrying the
// linear fields, and checks every particle with enough support, counting those at the free
// surface (within dx of the lattice faces).
template <int D>
void check_linear_fields(int n, double jitter, unsigned seed) {
  const double dx = 0.01, h = 1.75 * dx;
  const WendlandC2<D> kernel(h);
  const LinearFields<D> f;
  auto x = lattice<D>(n, dx, jitter, seed);
  auto P = make_particles<D>(x, dx, [&](const Vec<D>& p) { return f.rho(p); },
                             [&](const Vec<D>& p) { return f.v(p); });
  const auto nl = neighbours_of(P, kernel.support());
  run_gradient_pass<D>(P, nl, kernel, LinearEos{35.0, f.rho0}, Newtonian{0.0});

  std::size_t checked = 0, at_surface = 0, fallback = 0;
  const double lo = 0.5 * dx, hi = (n - 1.5) * dx;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    if (!(min_eigenvalue_of_M(P, nl, kernel, i) > 0.25 + 1e-9)) {
      ++fallback;
      continue;
    }
    ++checked;
    bool surface = false;
    for (int c = 0; c < D; ++c) surface = surface || P.x[i][c] < lo || P.x[i][c] > hi;
    at_surface += surface;
    EXPECT_LT((P.grad_rho[i] - f.a).norm(), 1e-10 * f.a.norm()) << "particle " << i;
    EXPECT_LT((P.grad_v[i] - f.A).norm(), 1e-10 * f.A.norm()) << "particle " << i;
  }
  // Face particles keep more than a quarter of their support normal to the face: they are
  // renormalised, and exact. (Corner particles may fall back.)
  EXPECT_GT(at_surface, static_cast<std::size_t>(D * 2 * (n - 4)));
  EXPECT_GT(checked, P.n_material / 2);
  EXPECT_LT(fallback, P.n_material / 4);
}

TEST(GradientRenormalised, LinearFieldsExact2D) { check_linear_fields<2>(16, 0.0, 1); }
TEST(GradientRenormalised, LinearFieldsExact3D) { check_linear_fields<3>(7, 0.0, 1); }
TEST(GradientRenormalised, LinearFieldsExactJittered2D) { check_linear_fields<2>(16, 0.25, 7); }
TEST(GradientRenormalised, LinearFieldsExactJittered3D) { check_linear_fields<3>(7, 0.2, 11); }

// The renormalisation matters: without L the plain SPH gradient at a free surface is off by
// tens of percent, so the test above would catch a missing or wrong L.
TEST(GradientRenormalised, PlainGradientAtSurfaceIsNotExact) {
  const double dx = 0.01, h = 1.75 * dx;
  const WendlandC2<2> kernel(h);
  const LinearFields<2> f;
  const int n = 16;
  auto x = lattice<2>(n, dx);
  auto P = make_particles<2>(x, dx, [&](const Vec<2>& p) { return f.rho(p); },
                             [&](const Vec<2>& p) { return f.v(p); });
  const auto nl = neighbours_of(P, kernel.support());
  const std::size_t i = sph::test::lattice_index<2>(n, {8, n - 1});  // middle of the top face
  Vec<2> plain = Vec<2>::Zero();
  for (const auto* it = nl.begin(i); it != nl.end(i); ++it)
    plain += (P.mass[*it] / P.rho[*it]) * (P.rho[*it] - P.rho[i]) * kernel.grad(P.x[i] - P.x[*it]);
  EXPECT_GT((plain - f.a).norm(), 0.2 * f.a.norm());
  run_gradient_pass<2>(P, nl, kernel, LinearEos{35.0, f.rho0}, Newtonian{0.0});
  EXPECT_LT((P.grad_rho[i] - f.a).norm(), 1e-10 * f.a.norm());
}

TEST(GradientRenormalised, PassFillsPressureStressAndKernelSum) {
  const double dx = 0.01, h = 1.75 * dx;
  const WendlandC2<2> kernel(h);
  const LinearFields<2> f;
  const int n = 12;
  auto x = lattice<2>(n, dx);
  auto P = make_particles<2>(x, dx, [&](const Vec<2>& p) { return f.rho(p); },
                             [&](const Vec<2>& p) { return f.v(p); });
  const auto nl = neighbours_of(P, kernel.support());
  const LinearEos eos{35.0, f.rho0};
  const Newtonian fluid{1e-3};
  run_gradient_pass<2>(P, nl, kernel, eos, fluid);
  const std::size_t c = sph::test::lattice_index<2>(n, {6, 6});
  EXPECT_DOUBLE_EQ(P.p[c], eos.pressure(P.rho[c]));
  const Mat<2> tau = fluid.stress<2>(f.A, P.p[c]);
  EXPECT_LT((P.sigma[c] - (tau - P.p[c] * Mat<2>::Identity())).norm(), 1e-10 * tau.norm());
  EXPECT_NEAR(P.strain_rate[c], strain_rate_norm<2>(deviatoric_strain_rate<2>(f.A)), 1e-9);
  // W~ = sum_j V_j W_ij + V_i W(0): about 1 inside, about 0.7 on a face (half the support, but the row itself weighs most).
  EXPECT_NEAR(P.kernel_sum[c], 1.0, 0.01);
  const std::size_t face = sph::test::lattice_index<2>(n, {6, n - 1});
  EXPECT_GT(P.kernel_sum[face], 0.5);
  EXPECT_LT(P.kernel_sum[face], 0.8);
}

TEST(GradientRenormalisation, InverseWhenWellConditioned) {
  Mat<2> M;
  M << 1.1, 0.2, 0.2, 0.9;
  EXPECT_LT((renormalisation<2>(M) * M - Mat<2>::Identity()).norm(), 1e-13);
  Mat<3> M3;
  M3 << 1.0, 0.1, -0.05, 0.1, 0.8, 0.02, -0.05, 0.02, 0.5;
  EXPECT_LT((renormalisation<3>(M3) * M3 - Mat<3>::Identity()).norm(), 1e-13);
  EXPECT_LT((renormalisation<2>(Mat<2>(Vec<2>(1.0, 0.3).asDiagonal())) -
             Mat<2>(Vec<2>(1.0, 1.0 / 0.3).asDiagonal()))
                .norm(),
            1e-13);
}

TEST(GradientRenormalisation, FallsBackToIdentityWhenBadlyConditioned) {
  // Smallest eigenvalue below the threshold 0.25: the particle has lost its support on one
  // side; the code returns I (plain SPH gradient), not a huge inverse.
  const Mat<2> thin = Vec<2>(1.0, 0.1).asDiagonal();
  EXPECT_EQ(renormalisation<2>(thin), Mat<2>::Identity());
  Mat<2> rank1;
  rank1 << 0.5, 0.5, 0.5, 0.5;  // eigenvalues 1 and 0
  EXPECT_EQ(renormalisation<2>(rank1), Mat<2>::Identity());
  const Mat<3> neg = Vec<3>(1.0, 1.0, -0.5).asDiagonal();
  EXPECT_EQ(renormalisation<3>(neg), Mat<3>::Identity());
  Mat<3> nan = Mat<3>::Identity();
  nan(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(renormalisation<3>(nan), Mat<3>::Identity());
  // The threshold is a parameter: just above it inverts, just below it does not.
  const Mat<2> edge = Vec<2>(1.0, 0.3).asDiagonal();
  EXPECT_NEAR(renormalisation<2>(edge, 0.29)(1, 1), 1.0 / 0.3, 1e-12);
  EXPECT_EQ(renormalisation<2>(edge, 0.31), Mat<2>::Identity());
}

// A particle with a single neighbour has a rank-1 M: the pass falls back to the plain sum.
TEST(GradientRenormalisation, IsolatedPairUsesPlainGradient) {
  const double dx = 0.01, h = 1.75 * dx;
  const WendlandC2<2> kernel(h);
  std::vector<Vec<2>> x{Vec<2>(0.0, 0.0), Vec<2>(1.2 * dx, 0.5 * dx)};
  auto P = make_particles<2>(x, dx, [](const Vec<2>& p) { return 1000.0 + 2000.0 * p[0]; },
                             [](const Vec<2>& p) { return Vec<2>(3.0 * p[1], 0.0); });
  const auto nl = neighbours_of(P, kernel.support());
  ASSERT_EQ(nl.count(0), 1u);
  run_gradient_pass<2>(P, nl, kernel, LinearEos{35.0, 1000.0}, Newtonian{0.0});
  const Vec<2> gw = kernel.grad(P.x[0] - P.x[1]);
  const double V1 = P.mass[1] / P.rho[1];
  const Vec<2> expected = V1 * (P.rho[1] - P.rho[0]) * gw;
  EXPECT_LT((P.grad_rho[0] - expected).norm(), 1e-12 * expected.norm());
  EXPECT_TRUE(P.grad_v[0].allFinite());
}

}  // namespace
