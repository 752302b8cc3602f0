// Artificial viscosity, Eq. 10 in its corrected form (docs/theory/scheme.md) (ForcePass in passes.hpp):
//   alpha h c rho0 sum_j m_j/(rho_i rho_j) pi_ij grad_i W_ij,
//   pi_ij = min(0, v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2).
// Zero stress and zero gravity isolate it in dv.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core_test_util.hpp"

namespace {

using namespace sph;
using sph::test::force_parameters_d;
using sph::test::make_particles;
using sph::test::neighbours_of;
using sph::test::run_force_pass;

constexpr double kDx = 0.01;
constexpr double kRho0 = 1680.0;

// Two particles on the x axis, a distance d apart, with velocities u0 and u1.
Particles<2> pair_of(double d, const Vec<2>& u0, const Vec<2>& u1) {
  std::vector<Vec<2>> x{Vec<2>(0.0, 0.0), Vec<2>(d, 0.0)};
  auto P = make_particles<2>(x, kDx, [](const Vec<2>& p) { return kRho0 + 30.0 * p[0] / kDx; },
                             [](const Vec<2>&) { return Vec<2>::Zero(); });
  P.v[0] = u0;
  P.v[1] = u1;
  return P;
}

TEST(ViscosityArtificial, ApproachingPairIsPushedApart) {
  const double h = 1.75 * kDx, d = 1.3 * kDx;
  const WendlandC2<2> kernel(h);
  const auto fp = force_parameters_d<2>(kDx, 0.04, 0.1);
  auto P = pair_of(d, Vec<2>(0.5, 0.1), Vec<2>(-0.7, 0.2));  // closing at 1.2 m/s
  const auto nl = neighbours_of(P, kernel.support());
  run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
  // Particle 0 (left) decelerates to the left, particle 1 to the right.
  EXPECT_LT(P.dv[0][0], 0.0);
  EXPECT_GT(P.dv[1][0], 0.0);
  EXPECT_EQ(P.dv[0][1], 0.0);  // central force along x_ij
  // The value of the formula.
  const Vec<2> xij = P.x[0] - P.x[1];
  const Vec<2> vij = P.v[0] - P.v[1];
  const double pi_ij = vij.dot(xij) / (xij.squaredNorm() + 0.01 * h * h);
  const Vec<2> expected = fp.alpha * h * fp.sound_speed * fp.rho0 * P.mass[1] / (P.rho[0] * P.rho[1]) *
                          pi_ij * kernel.grad(xij);
  EXPECT_LT((P.dv[0] - expected).norm(), 1e-12 * expected.norm());
  // Equal and opposite momentum change.
  EXPECT_LT((P.mass[0] * P.dv[0] + P.mass[1] * P.dv[1]).norm(), 1e-12 * P.mass[0] * P.dv[0].norm());
  // And it is linear in alpha (alpha = 0.04 in the paper).
  auto fp2 = fp;
  fp2.alpha = 0.08;
  run_force_pass<2>(P, nl, kernel, fp2, Vec<2>::Zero());
  EXPECT_NEAR(P.dv[0][0], 2.0 * expected[0], 1e-12 * std::abs(expected[0]));
}

// With a Coulomb floor the force pass also sums, per particle, the viscosity from the floor's
// images weighted by their mu (the normal push that the floor's friction follows), and
// leaves dv as it was.
TEST(ViscosityArtificial, FloorPushIsTheViscosityOfFrictionImagesTimesMu) {
  const double h = 1.75 * kDx, d = 1.3 * kDx;
  const WendlandC2<2> kernel(h);
  const auto fp = force_parameters_d<2>(kDx, 0.04, 0.1);
  auto P = pair_of(d, Vec<2>(0.5, 0.1), Vec<2>(-0.7, 0.2));
  const auto nl = neighbours_of(P, kernel.support());
  run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
  const std::vector<Vec<2>> plain = P.dv;
  // Particle 1 stands for an image of a floor with mu = 0.4; particle 0 for no image.
  const std::vector<double> mu{0.0, 0.4};
  std::vector<Vec<2>> push(2, Vec<2>::Constant(7.0));
  sph::Records<ForcePass<2, true>::kRecordWidth> records;
  ForcePass<2, true>::pack(P, mu.data(), records);
  ForcePass<2, true> pass{P, fp, Vec<2>::Zero(), records.data(), push.data()};
  pair_loop<2>(P.x, nl, kernel, 0, P.n_material, pass);
  EXPECT_LT((P.dv[0] - plain[0]).norm(), 1e-14 * plain[0].norm());
  EXPECT_LT((P.dv[1] - plain[1]).norm(), 1e-14 * plain[1].norm());
  EXPECT_LT((push[0] - 0.4 * plain[0]).norm(), 1e-12 * plain[0].norm());  // all of dv[0] is viscous here
  EXPECT_EQ(push[1], Vec<2>::Zero());  // its neighbour is no image
}

TEST(ViscosityArtificial, SeparatingPairFeelsNothing) {
  const double h = 1.75 * kDx;
  const WendlandC2<2> kernel(h);
  const auto fp = force_parameters_d<2>(kDx, 0.04, 0.1);
  for (const auto& [u0, u1] : {std::pair{Vec<2>(-0.5, 0.0), Vec<2>(0.7, 0.0)},   // receding
                               std::pair{Vec<2>(0.0, 0.4), Vec<2>(0.0, -0.4)},   // shearing: v.x = 0
                               std::pair{Vec<2>(-0.1, 3.0), Vec<2>(0.0, -2.0)}}) {
    auto P = pair_of(1.3 * kDx, u0, u1);
    const auto nl = neighbours_of(P, kernel.support());
    run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
    EXPECT_EQ(P.dv[0], Vec<2>::Zero());
    EXPECT_EQ(P.dv[1], Vec<2>::Zero());
  }
}

// Random cloud, random velocities, zero stress: the viscosity only removes kinetic energy
// (sum_i m_i v_i . dv_i <= 0, each pair contributes alpha h c rho0 m_i m_j/(rho_i rho_j)
// (v_ij.x_ij)^2 F / (r^2 + 0.01 h^2) <= 0) and conserves momentum.
template <int D>
void check_cloud(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double h = 1.75 * kDx;
  const WendlandC2<D> kernel(h);
  const int N = D == 2 ? 700 : 300;
  const double L = D == 2 ? 25 * kDx : 6 * kDx;
  std::vector<Vec<D>> x(N);
  for (auto& p : x)
    for (int a = 0; a < D; ++a) p[a] = L * u(rng);
  auto P = make_particles<D>(
      x, kDx, [&](const Vec<D>&) { return kRho0 * (0.97 + 0.06 * u(rng)); },
      [&](const Vec<D>&) {
        Vec<D> v;
        for (int a = 0; a < D; ++a) v[a] = 2.0 * (u(rng) - 0.5);
        return v;
      });
  for (auto& m : P.mass) m *= 0.5 + u(rng);
  const auto nl = neighbours_of(P, kernel.support());
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  run_force_pass<D>(P, nl, kernel, fp, Vec<D>::Zero());
  double power = 0.0, scale = 0.0;
  Vec<D> momentum = Vec<D>::Zero();
  double mscale = 0.0;
  std::size_t pushed = 0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    power += P.mass[i] * P.v[i].dot(P.dv[i]);
    scale += P.mass[i] * P.v[i].norm() * P.dv[i].norm();
    momentum += P.mass[i] * P.dv[i];
    mscale += P.mass[i] * P.dv[i].norm();
    pushed += P.dv[i].squaredNorm() > 0.0;
  }
  ASSERT_GT(scale, 0.0);
  EXPECT_GT(pushed, P.n_material / 2);
  EXPECT_LT(power, 0.0);
  EXPECT_LT(power, -1e-3 * scale);  // strictly dissipative, not round-off
  EXPECT_LT(momentum.norm(), 1e-12 * mscale);

  // With alpha = 0 (and zero stress) nothing is left.
  auto fp0 = fp;
  fp0.alpha = 0.0;
  run_force_pass<D>(P, nl, kernel, fp0, Vec<D>::Zero());
  for (std::size_t i = 0; i < P.n_material; ++i) EXPECT_EQ(P.dv[i], Vec<D>::Zero());
}

TEST(ViscosityArtificial, OnlyRemovesEnergyAndConservesMomentum2D) { check_cloud<2>(23); }
TEST(ViscosityArtificial, OnlyRemovesEnergyAndConservesMomentum3D) { check_cloud<3>(29); }

// Per pair, the work of the viscous forces on (i, j) is never positive: 200 isolated pairs
// (10 dx apart, so that no two pairs interact) with random offsets and velocities.
TEST(ViscosityArtificial, EveryPairDissipates) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h = 1.75 * kDx;
  const WendlandC2<3> kernel(h);
  const auto fp = force_parameters_d<3>(kDx, 0.04, 0.1);
  const int pairs = 200;
  std::vector<Vec<3>> x;
  for (int k = 0; k < pairs; ++k) {
    const Vec<3> base(10.0 * kDx * k, 0.0, 0.0);
    x.push_back(base);
    x.push_back(base + Vec<3>(u(rng), u(rng), u(rng)) * kDx * 1.9);
  }
  auto P = make_particles<3>(x, kDx, [](const Vec<3>&) { return kRho0; },
                             [&](const Vec<3>&) { return Vec<3>(u(rng), u(rng), u(rng)); });
  const auto nl = neighbours_of(P, kernel.support());
  run_force_pass<3>(P, nl, kernel, fp, Vec<3>::Zero());
  int approaching_pairs = 0;
  for (int k = 0; k < pairs; ++k) {
    const std::size_t a = 2 * k, b = 2 * k + 1;
    ASSERT_EQ(nl.count(a), 1u);
    const double work = P.mass[a] * P.v[a].dot(P.dv[a]) + P.mass[b] * P.v[b].dot(P.dv[b]);
    const bool approaching = (P.v[a] - P.v[b]).dot(P.x[a] - P.x[b]) < 0.0;
    approaching_pairs += approaching;
    if (approaching) {
      EXPECT_LT(work, 0.0) << "pair " << k;
    } else {
      EXPECT_EQ(work, 0.0) << "pair " << k;
    }
  }
  EXPECT_GT(approaching_pairs, 50);
  EXPECT_LT(approaching_pairs, 150);
}

}  // namespace
