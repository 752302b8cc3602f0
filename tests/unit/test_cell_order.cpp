// Neighbour lists in key order (neighbours.hpp): the lists of a rank's particles, binned with
// only the particles near them and in another local order, are those of the whole set, entry
// for entry. This is what makes sums over neighbours the same on any number of ranks.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include "core/neighbours.hpp"

namespace {

using sph::CellGrid;
using sph::NeighbourList;
using sph::Vec;

// The keys of i's list, in list order.
std::vector<std::uint64_t> keys_of(const NeighbourList& nl, std::size_t i, const std::vector<std::uint64_t>& key) {
  std::vector<std::uint64_t> out;
  for (const std::uint32_t* j = nl.begin(i); j != nl.end(i); ++j) out.push_back(key[*j]);
  return out;
}

TEST(CellOrder, SubsetInAnotherOrderGivesTheSameLists) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = 6000;
  const double radius = 0.12;
  std::vector<Vec<3>> x(n);
  for (auto& p : x) p = Vec<3>(u(rng), u(rng), 0.5 * u(rng));
  std::vector<std::uint64_t> key(n);
  std::iota(key.begin(), key.end(), 0);
  std::shuffle(key.begin(), key.end(), rng);  // keys unrelated to the index order

  CellGrid<3> full;
  full.build(x, radius, &key);
  NeighbourList all;
  all.build<3>(full, x, 0, n, radius, [](std::size_t, std::size_t) { return true; });

  // A "rank": the points with x in [0.6, 0.9) first, then every point within the radius of
  // that slab (its halo), all in a shuffled order and shifted in index by the others.
  std::vector<std::size_t> owned, halo;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i][0] >= 0.6 && x[i][0] < 0.9) owned.push_back(i);
    else if (x[i][0] > 0.6 - radius && x[i][0] < 0.9 + radius) halo.push_back(i);
  }
  std::shuffle(owned.begin(), owned.end(), rng);
  std::shuffle(halo.begin(), halo.end(), rng);
  std::vector<std::size_t> local = owned;
  local.insert(local.end(), halo.begin(), halo.end());
  std::vector<Vec<3>> lx;
  std::vector<std::uint64_t> lkey;
  for (std::size_t g : local) { lx.push_back(x[g]); lkey.push_back(key[g]); }
  CellGrid<3> part;
  part.build(lx, radius, &lkey);
  NeighbourList mine;
  mine.build<3>(part, lx, 0, owned.size(), radius, [](std::size_t, std::size_t) { return true; });

  std::size_t entries = 0;
  for (std::size_t q = 0; q < owned.size(); ++q) {
    const auto a = keys_of(all, owned[q], key), b = keys_of(mine, q, lkey);
    ASSERT_EQ(a, b) << "list of point " << owned[q];
    entries += a.size();
  }
  EXPECT_GT(entries, 20 * owned.size());  // the lists are not trivially short
}

}  // namespace
