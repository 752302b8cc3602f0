// The decomposition under mpirun (registered at 1, 2, 3 and 4 ranks): ORB balance and
// ownership, migration that loses and duplicates nothing, and a halo that holds every
// particle within reach of an owned one (checked against all particles, gathered: brute force),
// and the momentum exchange with the walls summed over ranks as on one.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "parallel/collectives.hpp"
#include "parallel/decomposition.hpp"
#include "parallel/mpi_communicator.hpp"
#include "probes/probes.hpp"
#include "scene/scene.hpp"
#include "sim/setup.hpp"
#include "../unit/tagged_particles.hpp"

namespace {

using namespace sph;
using namespace sph::parallel;

Communicator* world = nullptr;

// The same random cloud on every rank: n material in a slab, nw walls under it.
Particles<3> cloud(std::size_t n, std::size_t nw, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Particles<3> P;
  for (std::size_t i = 0; i < n + nw; ++i) {
    const bool wall = i >= n;
    Vec<3> x(2.0 * u(rng), 0.5 * u(rng), wall ? -0.05 * u(rng) : 0.3 * u(rng) * u(rng));
    P.x.push_back(x); P.v.push_back(Vec<3>::Zero()); P.rho.push_back(1000.0 + i);
    P.p.push_back(0.0); P.mass.push_back(1.0);
    if (!wall) P.id.push_back(static_cast<std::int64_t>(i));
  }
  P.n_material = n;
  P.n_wall = nw;
  P.resize_all(n + nw);
  P.assign_keys();
  return P;
}

TEST(Orb, BalancedAndEveryPointOwnedByTheBoxHoldingIt) {
  Particles<3> P = cloud(20000, 0, 7);
  Decomposition<3> d(*world);
  d.distribute(P);
  // Each rank's share of the material within 1% of the mean (plus one lattice plane: none here).
  const double n = static_cast<double>(P.n_material);
  const double total = world->sum(n), mx = world->max(n);
  EXPECT_EQ(total, 20000.0);
  EXPECT_LT(mx / (total / world->size()) - 1.0, 0.01);
  for (std::size_t i = 0; i < P.n_material; ++i) {
    ASSERT_EQ(d.tree().owner(P.x[i]), world->rank());
    ASSERT_EQ(d.tree().box(world->rank()).distance2(P.x[i]), 0.0);
  }
}

// Brute force: all keys within `reach` of this rank's owned particles are present locally.
void expect_complete_halo(Particles<3>& P, double reach) {
  std::vector<double> mine;
  for (std::size_t j = 0; j < P.n_owned(); ++j) {
    pack(mine, P.key[j]);
    for (int a = 0; a < 3; ++a) mine.push_back(P.x[j][a]);
  }
  std::vector<double> all = world->gather(mine, 0);
  world->broadcast(all, 0);
  std::set<std::uint64_t> local(P.key.begin(), P.key.end());
  EXPECT_EQ(local.size(), P.size()) << "a particle is both owned and halo, or twice in the halo";
  std::size_t needed = 0;
  for (std::size_t k = 0; k < all.size(); k += 4) {
    std::uint64_t key;
    unpack(&all[k], key);
    const Vec<3> x(all[k + 1], all[k + 2], all[k + 3]);
    bool near = false;
    for (std::size_t i = 0; i < P.n_material && !near; ++i) near = (P.x[i] - x).squaredNorm() < reach * reach;
    if (!near) continue;
    ++needed;
    ASSERT_TRUE(local.count(key)) << "rank " << world->rank() << " lacks particle key " << key;
  }
  EXPECT_GT(needed, P.n_material);
}

TEST(Halo, HoldsEveryParticleWithinReachAndItsFields) {
  Particles<3> P = cloud(6000, 2000, 11);
  Decomposition<3> d(*world);
  d.distribute(P);
  const double reach = 0.08;
  d.build_halo(P, reach);
  expect_complete_halo(P, reach);
  // Fields travel with the halo: rho was set to 1000 + creation index, walls included.
  for (std::size_t j = P.n_owned(); j < P.size(); ++j) {
    const std::uint64_t k = P.key[j] >> 16;
    EXPECT_EQ(P.rho[j], 1000.0 + static_cast<double>(k)) << j;
    EXPECT_EQ(P.is_wall(j), k >= 6000) << j;
  }
  // A stage exchange refreshes them.
  for (std::size_t j = 0; j < P.n_owned(); ++j) P.v[j] = Vec<3>::Constant(double(P.key[j]));
  d.exchange(P, HaloStage::positions);
  const std::size_t walls = std::min(P.halo_wall_begin, P.size());
  for (std::size_t j = P.n_owned(); j < walls; ++j) EXPECT_EQ(P.v[j][0], double(P.key[j]));
  d.exchange(P, HaloStage::walls);
  for (std::size_t j = walls; j < P.size(); ++j) EXPECT_EQ(P.v[j][2], double(P.key[j]));
}

TEST(Migration, MovedParticlesArriveOnceWithTheirState) {
  Particles<3> P = cloud(8000, 1000, 5);
  Decomposition<3> d(*world);
  d.distribute(P);
  P.resize_material_state();
  // Shift everything by 0.4 m along x: many particles leave their box (and the load moves).
  for (std::size_t i = 0; i < P.n_material; ++i) {
    P.x[i][0] += 0.4;
    P.x_n[i] = P.x[i];
    P.dv[i] = Vec<3>::Constant(double(P.id[i]));
  }
  d.migrate(P, 0);
  double n = static_cast<double>(P.n_material), nw = static_cast<double>(P.n_wall);
  EXPECT_EQ(world->sum(n), 8000.0);
  EXPECT_EQ(world->sum(nw), 1000.0);
  for (std::size_t i = 0; i < P.n_material; ++i) {
    ASSERT_EQ(d.tree().owner(P.x[i]), world->rank());
    ASSERT_EQ(P.dv[i][1], double(P.id[i]));
    ASSERT_EQ(P.x_n[i], P.x[i]);
    ASSERT_EQ(P.key[i] >> 16, static_cast<std::uint64_t>(P.id[i]));
  }
  // Rebalanced (the shift unbalanced the boxes): below the threshold again.
  if (world->size() > 1) {
    EXPECT_LT(d.imbalance(P), 0.10);
  }
  d.build_halo(P, 0.08);
  expect_complete_halo(P, 0.08);
}

// A field added to the registry (Particles::for_each_field) travels with its particle.
TEST(Migration, AFieldAddedToTheListTravelsWithItsParticle) {
  sph::testing::TaggedParticles<3> P;
  static_cast<Particles<3>&>(P) = cloud(6000, 500, 11);
  P.resize_material_state();
  P.tag.resize(P.n_material);
  for (std::size_t i = 0; i < P.n_material; ++i) P.tag[i] = sph::testing::tag_of(P.id[i]);
  Decomposition<3> d(*world);
  d.distribute(P, /*with_state=*/true);
  std::set<std::int64_t> before(P.id.begin(), P.id.begin() + P.n_material);
  for (std::size_t i = 0; i < P.n_material; ++i) P.x[i][0] += 0.4;
  d.migrate_fields(P, 0);
  EXPECT_EQ(world->sum(static_cast<double>(P.n_material)), 6000.0);
  ASSERT_EQ(P.tag.size(), P.n_material);
  double arrived = 0;
  for (std::size_t i = 0; i < P.n_material; ++i) {
    ASSERT_EQ(P.tag[i], sph::testing::tag_of(P.id[i])) << "rank " << world->rank() << ", id " << P.id[i];
    arrived += before.count(P.id[i]) == 0;
  }
  if (world->size() > 1) EXPECT_GT(world->sum(arrived), 0.0) << "no particle changed rank";
}

TEST(ExactSum, SameBitsInAnyOrder) {
  std::vector<double> v;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 1000; ++i) v.push_back(u(rng) * (i % 3 == 0 ? 1e6 : 1e-6));
  // Each rank takes every R-th value from its own offset; the total is the same on any R.
  std::vector<double> mine;
  for (std::size_t i = world->rank(); i < v.size(); i += world->size()) mine.push_back(v[i]);
  std::vector<double> reversed(v.rbegin(), v.rend());
  SerialCommunicator one;
  EXPECT_EQ(exact_sum(*world, mine.data(), mine.size()), exact_sum(one, reversed.data(), reversed.size()));
  double naive = 0.0;
  for (double x : v) naive += x;
  double naive_rev = 0.0;
  for (double x : reversed) naive_rev += x;
  EXPECT_NE(naive, naive_rev) << "the data do not exercise the order";
}

// The force of the material on the walls (WallReactionPass) summed over each rank's own walls
// and then over the ranks is the serial one, per group of walls found by key: the walls near a
// cut see material of the other rank (the halo), which must count. The 3D collapse of
// tests/mpi: its floor is cut by every ORB plane under the block.
TEST(WallForces, SummedOverRanksByKeyAreTheSerialOnes) {
  const Scene s = load_scene(std::string(SPH_SOURCE_DIR) + "/tests/mpi/collapse-3d.toml", {});
  Domain<3> whole = build_tank<3>(s);
  whole.particles.assign_keys();
  const std::size_t nm = whole.particles.n_material, nw = whole.particles.n_wall;
  ASSERT_GT(nw, 100u);
  // Three groups of walls by key: the first third of the wall order, the second, the rest.
  KeyGroups groups;
  const auto& key = whole.particles.key;
  groups.add(key[nm], key[nm + nw / 3], 0);
  groups.add(key[nm + nw / 3], key[nm + 2 * nw / 3], 1);
  groups.add(key[nm + 2 * nw / 3], key[nm + nw - 1] + 1, 2);
  auto forces = [&](auto& solver) {
    for (int k = 0; k < 30; ++k) EXPECT_FALSE(solver.step());
    std::vector<double> f(9, 0.0);
    const auto fw = solver.wall_forces();
    for (std::size_t k = 0; k < fw.size(); ++k) {
      const long g = groups.find(solver.P.key[solver.P.n_material + k]);
      EXPECT_GE(g, 0);
      for (int a = 0; a < 3; ++a) f[3 * g + a] += fw[k][a];
    }
    return f;
  };
  auto serial = make_solver<3>(whole, granular_rheology(s));
  serial.evaluate();
  const std::vector<double> expected = forces(serial);

  Decomposition<3> d(*world);
  d.distribute(whole.particles);
  auto parallel = make_solver<3>(std::move(whole), granular_rheology(s));
  parallel.set_partition(&d);
  parallel.evaluate();
  std::vector<double> got = forces(parallel);
  world->sum(got);
  double scale = 0.0;
  for (double x : expected) scale = std::max(scale, std::abs(x));
  ASSERT_GT(scale, 1.0);  // N: the block's weight and its push on the floor
  for (std::size_t k = 0; k < got.size(); ++k) EXPECT_NEAR(got[k], expected[k], 1e-12 * scale) << "component " << k;
  if (world->size() > 1) {
    EXPECT_GT(world->sum(static_cast<double>(d.halo_particles())), 0.0);
  }
}

}  // namespace

int main(int argc, char** argv) {
  MpiSession mpi(argc, argv);
  world = &mpi.world();
  ::testing::InitGoogleTest(&argc, argv);
  if (world->rank() != 0) ::testing::GTEST_FLAG(output) = "";
  const int failed = RUN_ALL_TESTS();
  // Every rank's verdict counts.
  return world->max(static_cast<double>(failed)) > 0.0 ? 1 : 0;
}
