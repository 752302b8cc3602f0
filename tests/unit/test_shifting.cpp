// Particle shifting sum of Eq. 28 (the corrected form of docs/theory/scheme.md), accumulated by ForcePass into P.shift:
//   S_i = sum_j [1 + 0.2 (W_ij / W(dx))^4] grad_i W_ij m_j / (rho_i + rho_j),
//   delta r_i = -(dt v_max / h) (2h)^2 S_i   (Solver::shift_particles, coefficient 1).
#include <gtest/gtest.h>

#include <cmath>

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

template <int D>
Vec<D> zero_v(const Vec<D>&) { return Vec<D>::Zero(); }

// The sum computed independently, and the sum of the magnitudes of its terms.
template <int D>
std::pair<Vec<D>, double> shift_sum(const Particles<D>& P, const NeighbourList& nl,
                                    const WendlandC2<D>& k, double w_dx, std::size_t i) {
  Vec<D> s = Vec<D>::Zero();
  double mag = 0.0;
  for (const auto* it = nl.begin(i); it != nl.end(i); ++it) {
    const std::size_t j = *it;
    const Vec<D> xij = P.x[i] - P.x[j];
    const double q = k.W(xij.norm()) / w_dx;
    const Vec<D> t = (1.0 + 0.2 * std::pow(q, 4)) * k.grad(xij) * P.mass[j] / (P.rho[i] + P.rho[j]);
    s += t;
    mag += t.norm();
  }
  return {s, mag};
}

template <int D>
Vec<D> displacement(const Vec<D>& S, double dt, double vmax, double h) {
  return -(dt * vmax / h) * (2.0 * h) * (2.0 * h) * S;
}

template <int D>
void check_lattice() {
  const int n = D == 2 ? 11 : 9;
  const double h = 1.75 * kDx;
  const WendlandC2<D> kernel(h);
  auto P = make_particles<D>(lattice<D>(n, kDx), kDx, [](const Vec<D>&) { return kRho0; }, zero_v<D>);
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  std::array<int, D> mid;
  mid.fill(n / 2);
  const std::size_t c = lattice_index<D>(n, mid);
  auto top = mid;
  top[vertical_axis<D>()] = n - 1;
  const std::size_t t = lattice_index<D>(n, top);
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), {c, t});
  const auto [s, mag] = shift_sum(P, neighbours_of(P, kernel.support(), c, c + 1), kernel, fp.w_dx, c);
  ASSERT_GT(mag, 0.0);
  EXPECT_LT(P.shift[c].norm(), 1e-13 * mag);
  EXPECT_LT(s.norm(), 1e-13 * mag);
  // At a free surface grad W points into the material (all neighbours lie below), so the
  // sum is negative along the normal and delta r pushes the particle outwards, into the void:
  // the reason for the W~ threshold of Eq. 33.
  EXPECT_LT(P.shift[t][vertical_axis<D>()],
            -0.1 * shift_sum(P, neighbours_of(P, kernel.support(), t, t + 1), kernel, fp.w_dx, t).second);
}

TEST(ShiftingSum, ZeroInsidePerfectLattice2D) { check_lattice<2>(); }
TEST(ShiftingSum, ZeroInsidePerfectLattice3D) { check_lattice<3>(); }

// A particle pushed off its lattice site: the shift brings it back towards the site.
template <int D>
void check_displaced(const Vec<D>& offset) {
  const int n = D == 2 ? 11 : 9;
  const double h = 1.75 * kDx, dt = 2.5e-5, vmax = 2.0;
  const WendlandC2<D> kernel(h);
  auto x = lattice<D>(n, kDx);
  std::array<int, D> mid;
  mid.fill(n / 2);
  const std::size_t c = lattice_index<D>(n, mid);
  const Vec<D> site = x[c];
  x[c] += offset;
  auto P = make_particles<D>(x, kDx, [](const Vec<D>&) { return kRho0; }, zero_v<D>);
  P.rho[c] = kRho0 + 3.0;  // rho_i != rho_j checks the m_j / (rho_i + rho_j) weight
  const auto fp = force_parameters_d<D>(kDx, 0.04, 0.1);
  // A lattice neighbour on the side the particle moved towards.
  auto near = mid;
  near[0] += offset[0] > 0 ? 1 : -1;
  const std::size_t k = lattice_index<D>(n, near);
  run_force_pass_at<D>(P, kernel, fp, Vec<D>::Zero(), {c, k});
  const auto [s, mag] = shift_sum(P, neighbours_of(P, kernel.support(), c, c + 1), kernel, fp.w_dx, c);
  EXPECT_LT((P.shift[c] - s).norm(), 1e-12 * mag);
  const Vec<D> dr = displacement<D>(P.shift[c], dt, vmax, h);
  const Vec<D> back = site - P.x[c];
  EXPECT_GT(dr.dot(back), 0.0);                          // towards the site
  EXPECT_GT(dr.normalized().dot(back.normalized()), 0.9);  // and nearly straight at it
  EXPECT_LT(dr.norm(), back.norm());                     // without overshooting it
  // The neighbour it moved towards is pushed away from it.
  const Vec<D> drk = displacement<D>(P.shift[k], dt, vmax, h);
  EXPECT_GT(drk.dot(P.x[k] - P.x[c]), 0.0);
}

TEST(ShiftingSum, DisplacedParticleReturnsToSite2D) {
  check_displaced<2>(Vec<2>(0.15 * kDx, -0.1 * kDx));
  check_displaced<2>(Vec<2>(-0.3 * kDx, 0.05 * kDx));
}
TEST(ShiftingSum, DisplacedParticleReturnsToSite3D) {
  check_displaced<3>(Vec<3>(0.15 * kDx, -0.1 * kDx, 0.05 * kDx));
  check_displaced<3>(Vec<3>(-0.2 * kDx, 0.0, 0.25 * kDx));
}

// The weight of Eq. 28 is m_j / (rho_i + rho_j), about half of Sun et al.'s V_j.
TEST(ShiftingSum, WeightIsMassOverDensitySum) {
  const double h = 1.75 * kDx;
  const WendlandC2<2> kernel(h);
  std::vector<Vec<2>> x{Vec<2>(0.0, 0.0), Vec<2>(0.9 * kDx, 0.4 * kDx)};
  auto P = make_particles<2>(x, kDx, [](const Vec<2>&) { return kRho0; }, zero_v<2>);
  const auto nl = neighbours_of(P, kernel.support());
  const auto fp = force_parameters_d<2>(kDx, 0.04, 0.1);
  run_force_pass<2>(P, nl, kernel, fp, Vec<2>::Zero());
  const Vec<2> xij = P.x[0] - P.x[1];
  const double w = kernel.W(xij.norm());
  const Vec<2> expected = (1.0 + 0.2 * std::pow(w / kernel.W(kDx), 4)) * kernel.grad(xij) * P.mass[1] / (2.0 * kRho0);
  EXPECT_LT((P.shift[0] - expected).norm(), 1e-13 * expected.norm());
  EXPECT_LT((P.shift[0] + P.shift[1]).norm(), 1e-13 * expected.norm());
  // Closer than dx, (W/W(dx))^4 > 1: the tensile-instability term is active.
  EXPECT_GT(std::pow(w / kernel.W(kDx), 4), 1.0);
}

}  // namespace
