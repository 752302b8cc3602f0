// Rheology (Eq. 20 as in docs/theory/scheme.md) and the equation of state (Eq. 15).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "core/eos.hpp"
#include "core/rheology.hpp"

namespace {

using namespace sph;
constexpr double kDeg = std::numbers::pi / 180.0;

const BinghamMohrCoulomb kSand{std::tan(27.5 * kDeg), 0.0, 0.0, 1e-9};

// sqrt(1/2 t:t) of a 3D tensor.
double norm3(const Mat<3>& t) { return std::sqrt(0.5 * t.squaredNorm()); }

// The plane-strain (x-z) tensor embedded in 3D: rows/columns (x, y, z) with y out of plane.
Mat<3> embed(const Mat<2>& t2, double yy = 0.0) {
  Mat<3> t = Mat<3>::Zero();
  t(0, 0) = t2(0, 0);
  t(0, 2) = t2(0, 1);
  t(2, 0) = t2(1, 0);
  t(2, 2) = t2(1, 1);
  t(1, 1) = yy;
  return t;
}

Mat<3> random3(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Mat<3> m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = 10.0 * u(rng);
  return m;
}

Mat<2> random2(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Mat<2> m;
  m << 10.0 * u(rng), 10.0 * u(rng), 10.0 * u(rng), 10.0 * u(rng);
  return m;
}

TEST(RheologyStrainRate, DeviatoricPartOfSymmetricGradient3D) {
  std::mt19937 rng(1);
  for (int t = 0; t < 20; ++t) {
    const Mat<3> L = random3(rng);
    const Mat<3> g = deviatoric_strain_rate<3>(L);
    const Mat<3> sym = L + L.transpose();
    const Mat<3> expected = sym - (sym.trace() / 3.0) * Mat<3>::Identity();
    EXPECT_LT((g - expected).norm(), 1e-13 * expected.norm());
    EXPECT_NEAR(g.trace(), 0.0, 1e-12);
    EXPECT_LT((g - g.transpose()).norm(), 1e-13);
    EXPECT_NEAR(strain_rate_norm<3>(g), norm3(g), 1e-12 * norm3(g));
  }
  // Simple shear v_x = k z: gamma_xz = gamma_zx = k, ||gamma|| = k.
  Mat<3> L = Mat<3>::Zero();
  L(0, 2) = 4.0;
  EXPECT_NEAR(strain_rate_norm<3>(deviatoric_strain_rate<3>(L)), 4.0, 1e-14);
}

// 2D is plane strain: the out-of-plane deviatoric component -tr/3 (zero rate along y) counts
// in the norm. The 2D results equal those of the 3D tensor with a zero y row and column.
TEST(RheologyStrainRate, PlaneStrainNormIncludesOutOfPlaneComponent) {
  std::mt19937 rng(2);
  for (int t = 0; t < 20; ++t) {
    const Mat<2> L = random2(rng);
    const Mat<2> g2 = deviatoric_strain_rate<2>(L);
    const Mat<3> g3 = deviatoric_strain_rate<3>(embed(L));
    EXPECT_LT((embed(g2, g3(1, 1)) - g3).norm(), 1e-13 * g3.norm());
    EXPECT_NEAR(g3(1, 1), -(L + L.transpose()).trace() / 3.0, 1e-13 * g3.norm());
    EXPECT_NEAR(strain_rate_norm<2>(g2), norm3(g3), 1e-13 * norm3(g3));
  }
  // Uniaxial compression in x: L = diag(-1, 0). gamma = diag(-2, 0) - (-2/3) I3
  // = diag(-4/3, 2/3 (y), 2/3 (z)); ||gamma|| = sqrt(1/2 (16 + 4 + 4)/9) = sqrt(4/3).
  Mat<2> L = Mat<2>::Zero();
  L(0, 0) = -1.0;
  EXPECT_NEAR(strain_rate_norm<2>(deviatoric_strain_rate<2>(L)), std::sqrt(4.0 / 3.0), 1e-14);
}

// eta0 = 0: the stress norm is the yield stress for any non-zero strain rate.
TEST(RheologyBinghamMohrCoulomb, PlasticStressNormIsYieldStress3D) {
  std::mt19937 rng(3);
  const BinghamMohrCoulomb m{std::tan(30.0 * kDeg), 150.0, 0.0, 1e-9};
  for (double p : {0.0, 10.0, 2.5e3, 1e5}) {
    for (int t = 0; t < 10; ++t) {
      const Mat<3> L = random3(rng) * std::pow(10.0, t - 5);  // rates from 1e-5 to 1e4
      const Mat<3> tau = m.stress<3>(L, p);
      const double Y = 150.0 + p * std::tan(30.0 * kDeg);
      EXPECT_DOUBLE_EQ(m.yield_stress(p), Y);
      EXPECT_NEAR(norm3(tau), Y, 1e-12 * Y) << "p = " << p;
      EXPECT_NEAR(tau.trace(), 0.0, 1e-12 * Y);  // deviatoric
      EXPECT_LT((tau - tau.transpose()).norm(), 1e-12 * Y);
      // Coaxial with the strain rate.
      const Mat<3> g = deviatoric_strain_rate<3>(L);
      EXPECT_LT((tau - (Y / strain_rate_norm<3>(g)) * g).norm(), 1e-12 * Y);
    }
  }
}

TEST(RheologyBinghamMohrCoulomb, PlasticStressNormIsYieldStress2D) {
  std::mt19937 rng(4);
  for (double p : {1.0, 840.0, 3e4}) {
    for (int t = 0; t < 10; ++t) {
      const Mat<2> L = random2(rng) * std::pow(10.0, t - 5);
      const Mat<2> tau = kSand.stress<2>(L, p);
      const double Y = p * std::tan(27.5 * kDeg);
      // The stress is c gamma with the out-of-plane part c gamma_yy: its full norm is Y.
      const Mat<2> g = deviatoric_strain_rate<2>(L);
      const double c = tau.norm() / g.norm();
      const Mat<3> tau3 = embed(tau, c * -(L + L.transpose()).trace() / 3.0);
      EXPECT_NEAR(norm3(tau3), Y, 1e-12 * Y);
      EXPECT_NEAR(c * strain_rate_norm<2>(g), Y, 1e-12 * Y);
      // The in-plane part alone is smaller unless the flow is isochoric.
      EXPECT_LE(std::sqrt(0.5 * tau.squaredNorm()), Y * (1.0 + 1e-12));
    }
  }
  // Pure shear in the plane: no out-of-plane part, the in-plane norm is Y.
  Mat<2> L = Mat<2>::Zero();
  L(0, 1) = 0.7;
  const Mat<2> tau = kSand.stress<2>(L, 1000.0);
  EXPECT_NEAR(std::sqrt(0.5 * tau.squaredNorm()), 1000.0 * std::tan(27.5 * kDeg), 1e-9);
  EXPECT_NEAR(tau(0, 1), 1000.0 * std::tan(27.5 * kDeg), 1e-9);  // sign follows the shear
}

TEST(RheologyBinghamMohrCoulomb, NoTensileStrength) {
  Mat<3> L = Mat<3>::Zero();
  L(0, 2) = 2.0;
  EXPECT_EQ(kSand.yield_stress(-500.0), 0.0);
  EXPECT_EQ(kSand.stress<3>(L, -500.0), Mat<3>::Zero());
  // Cohesion survives tension: Y = cohesion.
  const BinghamMohrCoulomb cohesive{std::tan(27.5 * kDeg), 80.0, 0.0, 1e-9};
  EXPECT_DOUBLE_EQ(cohesive.yield_stress(-500.0), 80.0);
  EXPECT_NEAR(norm3(cohesive.stress<3>(L, -500.0)), 80.0, 1e-12);
}

TEST(RheologyBinghamMohrCoulomb, Eta0AddsViscousPart) {
  std::mt19937 rng(5);
  const double eta0 = 0.3;
  const BinghamMohrCoulomb visc{kSand.tan_phi, 20.0, eta0, 1e-9};
  const BinghamMohrCoulomb plastic{kSand.tan_phi, 20.0, 0.0, 1e-9};
  for (int t = 0; t < 10; ++t) {
    const Mat<3> L = random3(rng);
    const Mat<3> diff = visc.stress<3>(L, 700.0) - plastic.stress<3>(L, 700.0);
    const Mat<3> expected = eta0 * deviatoric_strain_rate<3>(L);
    EXPECT_LT((diff - expected).norm(), 1e-12 * expected.norm());
    const Mat<2> L2 = random2(rng);
    const Mat<2> d2 = visc.stress<2>(L2, 700.0) - plastic.stress<2>(L2, 700.0);
    EXPECT_LT((d2 - eta0 * deviatoric_strain_rate<2>(L2)).norm(), 1e-12 * d2.norm());
  }
}

// At rest the ratio gamma/||gamma|| is guarded: zero stress, no NaN. Below the floor the
// plastic stress scales down linearly and meets the yield surface continuously at the floor.
TEST(RheologyBinghamMohrCoulomb, GuardAtZeroStrainRate) {
  const double p = 2000.0, Y = p * kSand.tan_phi;
  const Mat<3> t0 = kSand.stress<3>(Mat<3>::Zero(), p);
  EXPECT_TRUE(t0.allFinite());
  EXPECT_EQ(t0, Mat<3>::Zero());
  const Mat<2> t02 = kSand.stress<2>(Mat<2>::Zero(), p);
  EXPECT_TRUE(t02.allFinite());
  EXPECT_EQ(t02, Mat<2>::Zero());

  const BinghamMohrCoulomb m{kSand.tan_phi, 0.0, 0.0, 1e-3};
  Mat<3> L = Mat<3>::Zero();
  L(0, 2) = 1.0;  // ||gamma|| = 1
  EXPECT_NEAR(norm3(m.stress<3>(L * 0.25e-3, p)), 0.25 * Y, 1e-9 * Y);
  EXPECT_NEAR(norm3(m.stress<3>(L * 1e-3, p)), Y, 1e-9 * Y);
  EXPECT_NEAR(norm3(m.stress<3>(L * 4e-3, p)), Y, 1e-9 * Y);
  // Never above the yield stress.
  for (double s = 1e-8; s < 10.0; s *= 3.0) EXPECT_LE(norm3(m.stress<3>(L * s, p)), Y * (1 + 1e-12));
}

TEST(RheologyNewtonian, StressIsViscosityTimesDeviatoricRate) {
  std::mt19937 rng(6);
  const Newtonian water{1e-3};
  for (int t = 0; t < 10; ++t) {
    const Mat<3> L = random3(rng);
    const Mat<3> tau = water.stress<3>(L, 123.0);
    const Mat<3> expected = 1e-3 * (L + L.transpose() - (2.0 / 3.0) * L.trace() * Mat<3>::Identity());
    EXPECT_LT((tau - expected).norm(), 1e-13 * expected.norm());
    EXPECT_NEAR(tau.trace(), 0.0, 1e-15);
  }
  // Simple shear v_x = k z in 2D: tau_xz = mu k (not 2 mu k, not mu k / 2).
  Mat<2> L = Mat<2>::Zero();
  L(0, 1) = 5.0;
  const Mat<2> tau = water.stress<2>(L, 0.0);
  EXPECT_NEAR(tau(0, 1), 5e-3, 1e-15);
  EXPECT_NEAR(tau(1, 0), 5e-3, 1e-15);
  EXPECT_NEAR(tau(0, 0), 0.0, 1e-15);
  // Independent of the pressure.
  EXPECT_EQ(water.stress<2>(L, 1e5), tau);
}

TEST(EosLinear, PressureAndInverse) {
  const LinearEos eos{35.0, 1680.0};
  EXPECT_DOUBLE_EQ(eos.pressure(1680.0), 0.0);
  EXPECT_NEAR(eos.pressure(1690.0), 1225.0 * 10.0, 1e-9);
  EXPECT_NEAR(eos.pressure(1670.0), -12250.0, 1e-9);
  for (double rho : {1500.0, 1679.9, 1680.0, 1700.0, 2000.0})
    EXPECT_NEAR(eos.density(eos.pressure(rho)), rho, 1e-12 * rho);
  for (double p : {-1e4, 0.0, 3.3e3, 2e5}) EXPECT_NEAR(eos.pressure(eos.density(p)), p, 1e-9);
  // Time step of Eq. 27 with the paper's numbers: dt = 0.2 h / c = 2.5e-5 s at dx = 2.5 mm.
  EXPECT_NEAR(0.2 * 1.75 * 2.5e-3 / eos.sound_speed, 2.5e-5, 1e-18);
}

}  // namespace
