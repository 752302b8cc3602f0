// ForcePass (passes.hpp), continuity and momentum parts: the delta-SPH density diffusion of
// Eqs. 9/11, the continuity term of Eq. 7 and the momentum equation Eq. 8. Each test switches
// off the other terms (zero velocity, zero stress, alpha or delta = 0, zero gravity) so that
// the term under test is alone in drho or dv.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core_test_util.hpp"

namespace {

using namespace sph;
using sph::test::force_parameters_d;
using sph::test::lattice;
using sph::test::lattice_index;
using sph::test::make_particles;
using sph::test::neighbours_of;
using sph::test::run_force_pass;
using sph::test::run_force_pass_at;

constexpr double kDx = 0.01;
constexpr double kRho0 = 1680.0;
constexpr double kC = 35.0;
constexpr double kG = 9.81;

template <int D>
Vec<D> zero_v(const Vec<D>&) { return Vec<D>::Zero(); }

// Sum over the neighbours of |each diffusion term| (the scale round-off is measured against).
template <int D>
double diffusion_scale(const Particles<D>& P, const NeighbourList& nl, const WendlandC2<D>& k,
                       const ForceParameters& fp, std::size_t i) {
  double s = 0.0;
  for (const auto* it = nl.begin(i); it != nl.end(i); ++it) {
    const std::size_t j = *it;
    const double r = (P.x[i] - P.x[j]).norm();
    s += (P.mass[j] / P.rho[j]) * 2.0 * std::abs(P.rho[j] - P.rho[i]) * std::abs(k.F(r));
  }
  return fp.delta * fp.h * fp.sound_speed * s;
}

// Hydrostatic column: rho = rho0 (1 + g (H - z) / c^2), linear in z, with grad_rho set to the
// exact gradient. Psi_ij . grad W_ij then vanishes pair by pair, so D rho/Dt = 0 everywhere,
// at the free surface too. With grad_rho = 0 instead, the surface particles diffuse.
template <int D>
void check_hydrostatic(int n) {
  const double h = 1.75 * kDx, H = (n - 1) * kDx;
  const WendlandC2<D> kernel(h);
  const int z = vertical_axis<D>();
  auto rho = [&](const Vec<D>& x) { return kRho0 * (1.0 + kG * (H - x[z]) / (kC * kC)); };
  Vec<D> grad = Vec<D>::Zero();
  grad[z] = -kRho0 * kG / (kC * kC);
  auto P = make_particles<D>(lattice<D>(n, kDx), kDx, rho, zero_v<D>);
  const auto nl = neighbours_of(P, kernel.support());
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  for (auto& g : P.grad_rho) g = grad;
  run_force_pass<D>(P, nl, kernel, fp, Vec<D>::Zero());
  for (std::size_t i = 0; i < P.n_material; ++i) {
    const double scale = diffusion_scale(P, nl, kernel, fp, i);
    ASSERT_GT(scale, 0.0);
    EXPECT_LT(std::abs(P.drho[i]), 1e-10 * scale) << "particle " << i;
    EXPECT_EQ(P.dv[i], Vec<D>::Zero());  // zero stress, zero velocity, zero gravity
  }

  // Without the gradient correction the top surface sees only denser neighbours below.
  for (auto& g : P.grad_rho) g.setZero();
  run_force_pass<D>(P, nl, kernel, fp, Vec<D>::Zero());
  std::array<int, D> top;
  top.fill(n / 2);
  top[z] = n - 1;
  const std::size_t t = lattice_index<D>(n, top);
  EXPECT_GT(P.drho[t], 0.3 * diffusion_scale(P, nl, kernel, fp, t));
}

TEST(DensityDiffusion, VanishesForHydrostaticLinearDensity2D) { check_hydrostatic<2>(14); }
TEST(DensityDiffusion, VanishesForHydrostaticLinearDensity3D) { check_hydrostatic<3>(7); }

// The gradients GradientPass computes are exact for the linear field wherever M is invertible,
// so the solver's own pass 1 + pass 2 leave a hydrostatic column's interior undisturbed.
TEST(DensityDiffusion, VanishesWithGradientsFromPass1) {
  const int n = 14;
  const double h = 1.75 * kDx, H = (n - 1) * kDx;
  const WendlandC2<2> kernel(h);
  auto rho = [&](const Vec<2>& x) { return kRho0 * (1.0 + kG * (H - x[1]) / (kC * kC)); };
  auto P = make_particles<2>(lattice<2>(n, kDx), kDx, rho, zero_v<2>);
  const auto nl = neighbours_of(P, kernel.support());
  sph::test::run_gradient_pass<2>(P, nl, kernel, LinearEos{kC, kRho0}, Newtonian{0.0});
  for (auto& s : P.sigma) s.setZero();
  const auto fp = force_parameters_d<2>(kDx, 0.04, 0.1);
  run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
  for (int a = 3; a < n - 3; ++a)
    for (int b = 3; b < n - 3; ++b) {
      const std::size_t i = lattice_index<2>(n, {a, b});
      EXPECT_LT(std::abs(P.drho[i]), 1e-9 * diffusion_scale(P, nl, kernel, fp, i));
    }
}

// A density dip at one particle: the diffusion raises it (and lowers its neighbours); a bump
// is lowered. The value equals delta h c sum_j V_j 2 (rho_j - rho_i) (-F(r_ij)).
template <int D>
void check_bump(double amplitude) {
  const int n = D == 2 ? 11 : 7;
  const double h = 1.75 * kDx;
  const WendlandC2<D> kernel(h);
  std::array<int, D> mid;
  mid.fill(n / 2);
  auto P = make_particles<D>(lattice<D>(n, kDx), kDx, [](const Vec<D>&) { return kRho0; }, zero_v<D>);
  const std::size_t c = lattice_index<D>(n, mid);
  P.rho[c] += amplitude;
  auto side = mid;
  side[0] += 1;
  const std::size_t s = lattice_index<D>(n, side);
  const auto nl = neighbours_of(P, kernel.support(), c, c + 1);
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), {c, s});

  double expected = 0.0;
  for (const auto* it = nl.begin(c); it != nl.end(c); ++it) {
    const std::size_t j = *it;
    expected += (P.mass[j] / P.rho[j]) * 2.0 * (P.rho[j] - P.rho[c]) * -kernel.F((P.x[c] - P.x[j]).norm());
  }
  expected *= fp.delta * fp.h * fp.sound_speed;
  EXPECT_NEAR(P.drho[c], expected, 1e-12 * std::abs(expected));
  if (amplitude < 0) {
    EXPECT_GT(P.drho[c], 0.0);
  } else {
    EXPECT_LT(P.drho[c], 0.0);
  }
  // Its lattice neighbour moves the other way.
  if (amplitude < 0) {
    EXPECT_LT(P.drho[s], 0.0);
  } else {
    EXPECT_GT(P.drho[s], 0.0);
  }
  // The pair (c, s) interacts through 2 (rho_s - rho_c)(-F): a rough magnitude check of the
  // scale delta h c (catches a lost factor h or c).
  EXPECT_GT(std::abs(P.drho[c]), 0.5 * fp.delta * fp.h * fp.sound_speed * std::abs(amplitude) *
                                     2.0 * std::abs(kernel.F(kDx)) * std::pow(kDx, D));
}

TEST(DensityDiffusion, RaisesADip2D) { check_bump<2>(-5.0); }
TEST(DensityDiffusion, LowersABump2D) { check_bump<2>(+5.0); }
TEST(DensityDiffusion, RaisesADip3D) { check_bump<3>(-5.0); }

// Psi_ij is symmetric and grad W antisymmetric: sum_i V_i (D rho_i/Dt)_diffusion = 0 for any
// density and gradient field (the diffusion only redistributes).
TEST(DensityDiffusion, ConservesVolumeWeightedDensity) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 12;
  const double h = 1.75 * kDx;
  const WendlandC2<2> kernel(h);
  auto P = make_particles<2>(lattice<2>(n, kDx, 0.3, 5), kDx,
                             [&](const Vec<2>&) { return kRho0 + 20.0 * u(rng); }, zero_v<2>);
  for (auto& g : P.grad_rho) g = Vec<2>(u(rng), u(rng)) * 1e3;
  const auto nl = neighbours_of(P, kernel.support());
  const auto fp = force_parameters_d<2>(kDx, 0.04, 0.1);
  run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
  double sum = 0.0, abs_sum = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    const double t = P.mass[i] / P.rho[i] * P.drho[i];
    sum += t;
    abs_sum += std::abs(t);
  }
  ASSERT_GT(abs_sum, 0.0);
  EXPECT_LT(std::abs(sum), 1e-12 * abs_sum);
}

// Eq. 7: D rho/Dt = rho_i sum_j V_j v_ij . grad W ~ -rho div v. Uniform expansion v = eps x
// lowers the density at rate D eps rho; a rigid rotation leaves it unchanged exactly.
template <int D>
void check_continuity() {
  const int n = D == 2 ? 13 : 9;
  const double h = 1.75 * kDx, eps = 0.2;
  const WendlandC2<D> kernel(h);
  auto P = make_particles<D>(lattice<D>(n, kDx), kDx, [](const Vec<D>&) { return kRho0; },
                             [&](const Vec<D>& x) { return Vec<D>(eps * x); });
  const auto fp = force_parameters_d<D>(kDx, 0.0, 0.1);
  std::array<int, D> mid;
  mid.fill(n / 2);
  const std::size_t c = lattice_index<D>(n, mid);
  auto top = mid;
  top[vertical_axis<D>()] = n - 1;
  std::array<int, D> corner;
  corner.fill(0);
  const std::vector<std::size_t> which{c, lattice_index<D>(n, top), lattice_index<D>(n, corner)};
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), which);
  EXPECT_NEAR(P.drho[c], -D * eps * kRho0, 0.01 * D * eps * kRho0);

  Mat<D> W = Mat<D>::Zero();  // skew: rigid rotation
  W(0, 1) = 1.5;
  W(1, 0) = -1.5;
  for (std::size_t i = 0; i < P.n_material; ++i) P.v[i] = W * P.x[i];
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), which);
  for (const std::size_t i : which) EXPECT_NEAR(P.drho[i], 0.0, 1e-9 * kRho0);
}

TEST(Continuity, ExpansionAndRotation2D) { check_continuity<2>(); }
TEST(Continuity, ExpansionAndRotation3D) { check_continuity<3>(); }

// A fixed virtual (wall) neighbour enters Eq. 7 with its true zero velocity (v_ij = v_i), not
// its extrapolated no-slip velocity, and takes no part in the density diffusion.
TEST(Continuity, WallNeighbourUsesMaterialVelocityAndNoDiffusion) {
  const double h = 1.75 * kDx;
  const WendlandC2<2> kernel(h);
  std::vector<Vec<2>> x{Vec<2>(0.0, 0.0), Vec<2>(0.8 * kDx, -0.6 * kDx)};
  auto P = make_particles<2>(x, kDx, [](const Vec<2>&) { return kRho0; }, zero_v<2>);
  P.n_material = 1;
  P.n_wall = 1;
  P.resize_material_state();
  P.v[0] = Vec<2>(0.3, -0.4);
  P.v[1] = Vec<2>(-0.3, 0.4);  // extrapolated no-slip velocity of the wall particle
  P.rho[1] = kRho0 + 10.0;     // would diffuse if the wall took part
  const auto nl = neighbours_of(P, kernel.support());
  ASSERT_EQ(nl.count(0), 1u);
  const auto fp = force_parameters_d<2>(kDx, 0.0, 0.1);
  run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
  const double expected = P.rho[0] * (P.mass[1] / P.rho[1]) * P.v[0].dot(kernel.grad(P.x[0] - P.x[1]));
  EXPECT_NEAR(P.drho[0], expected, 1e-12 * std::abs(expected));
}

// Eq. 8 is antisymmetric in i, j for any stress field: sum_i m_i Dv_i/Dt = 0.
template <int D>
void check_momentum_conservation(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double h = 1.75 * kDx;
  const WendlandC2<D> kernel(h);
  const int N = D == 2 ? 600 : 300;
  const double L = D == 2 ? 25 * kDx : 6 * kDx;
  std::vector<Vec<D>> x(N);
  for (auto& p : x)
    for (int a = 0; a < D; ++a) p[a] = L * u(rng);
  auto P = make_particles<D>(x, kDx, [&](const Vec<D>&) { return kRho0 * (0.95 + 0.1 * u(rng)); }, zero_v<D>);
  for (std::size_t i = 0; i < P.n_material; ++i) {
    P.mass[i] *= 0.5 + u(rng);
    Mat<D> S;
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < D; ++c) S(r, c) = 1e4 * (u(rng) - 0.5);
    P.sigma[i] = S + S.transpose();
  }
  const auto nl = neighbours_of(P, kernel.support());
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  run_force_pass<D>(P, nl, kernel, fp, Vec<D>::Zero());
  Vec<D> total = Vec<D>::Zero();
  double scale = 0.0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    total += P.mass[i] * P.dv[i];
    scale += P.mass[i] * P.dv[i].norm();
  }
  ASSERT_GT(scale, 0.0);
  EXPECT_LT(total.norm(), 1e-12 * scale);
}

TEST(Momentum, ConservedForArbitraryStress2D) { check_momentum_conservation<2>(17); }
TEST(Momentum, ConservedForArbitraryStress3D) { check_momentum_conservation<3>(19); }

// A uniform isotropic pressure exerts no force inside a lattice (sum_j grad W_ij = 0 by
// symmetry) and pushes the free-surface particles outwards.
template <int D>
void check_uniform_pressure() {
  const int n = D == 2 ? 13 : 9;
  const double h = 1.75 * kDx, p = 2.0e4;
  const WendlandC2<D> kernel(h);
  auto P = make_particles<D>(lattice<D>(n, kDx), kDx, [](const Vec<D>&) { return kRho0; }, zero_v<D>);
  for (auto& s : P.sigma) s = -p * Mat<D>::Identity();
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  const double scale = p / (kRho0 * kDx);  // the size of a one-sided pressure force per mass
  const int z = vertical_axis<D>();
  std::vector<std::size_t> interior;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    bool inside = true;  // full support: at least 4 lattice layers on every side
    for (int a = 0; a < D; ++a) inside = inside && P.x[i][a] > 3.5 * kDx && P.x[i][a] < (n - 4.5) * kDx;
    if (inside) interior.push_back(i);
  }
  ASSERT_FALSE(interior.empty());
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), interior);
  for (const std::size_t i : interior) {
    EXPECT_LT(P.dv[i].norm(), 1e-10 * scale) << "particle " << i;
  }
  std::array<int, D> top, bottom;
  top.fill(n / 2);
  bottom.fill(n / 2);
  top[z] = n - 1;
  bottom[z] = 0;
  const std::size_t t = lattice_index<D>(n, top), b = lattice_index<D>(n, bottom);
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), {t, b});
  EXPECT_GT(P.dv[t][z], 0.1 * scale);
  EXPECT_LT(P.dv[b][z], -0.1 * scale);
}

TEST(Momentum, UniformPressureNoInteriorForce2D) { check_uniform_pressure<2>(); }
TEST(Momentum, UniformPressureNoInteriorForce3D) { check_uniform_pressure<3>(); }

// Inside, Eq. 8 approximates div(sigma)/rho: a linear pressure p = p0 + G z accelerates by
// -G/rho, and a linear shear stress sigma_xz = S z by S/rho along x.
template <int D>
void check_stress_divergence() {
  const int n = D == 2 ? 13 : 9;
  const double h = 1.75 * kDx, G = 1.6e5, S = 8.0e4, p0 = 1e3;
  const WendlandC2<D> kernel(h);
  const int z = vertical_axis<D>();
  auto P = make_particles<D>(lattice<D>(n, kDx), kDx, [](const Vec<D>&) { return kRho0; }, zero_v<D>);
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  std::array<int, D> mid;
  mid.fill(n / 2);
  const std::size_t c = lattice_index<D>(n, mid);

  for (std::size_t i = 0; i < P.n_material; ++i) P.sigma[i] = -(p0 + G * P.x[i][z]) * Mat<D>::Identity();
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), {c});
  Vec<D> expected = Vec<D>::Zero();
  expected[z] = -G / kRho0;
  EXPECT_LT((P.dv[c] - expected).norm(), 0.01 * expected.norm());

  for (std::size_t i = 0; i < P.n_material; ++i) {
    P.sigma[i].setZero();
    P.sigma[i](0, z) = P.sigma[i](z, 0) = S * P.x[i][z];
  }
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), {c});
  expected.setZero();
  expected[0] = S / kRho0;
  EXPECT_LT((P.dv[c] - expected).norm(), 0.01 * expected.norm());
}

TEST(Momentum, StressDivergence2D) { check_stress_divergence<2>(); }
TEST(Momentum, StressDivergence3D) { check_stress_divergence<3>(); }

TEST(Momentum, GravityAdded) {
  const double h = 1.75 * kDx;
  const WendlandC2<2> kernel(h);
  auto P = make_particles<2>(lattice<2>(5, kDx), kDx, [](const Vec<2>&) { return kRho0; }, zero_v<2>);
  const auto nl = neighbours_of(P, kernel.support());
  const Vec<2> g(4.3, -8.8);
  run_force_pass<2>(P, nl, kernel, force_parameters_d<2>(kDx, 0.04, 0.1), g);
  for (std::size_t i = 0; i < P.n_material; ++i) EXPECT_EQ(P.dv[i], g);
}

}  // namespace
