// Cell-linked-list neighbour search (neighbours.hpp) against a brute-force O(N^2) search.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <vector>

#include "core/neighbours.hpp"
#include "core/pair_loop.hpp"

namespace {

using sph::CellGrid;
using sph::NeighbourList;
using sph::Vec;

template <int D>
std::vector<Vec<D>> random_points(int n, double L, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, L);
  std::vector<Vec<D>> x(n);
  for (auto& p : x)
    for (int a = 0; a < D; ++a) p[a] = u(rng);
  return x;
}

// Adds `n` points in a ball of radius `r` around `c` (a clump denser than any list stride).
template <int D>
void add_cluster(std::vector<Vec<D>>& x, const Vec<D>& c, double r, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < n; ++k) {
    Vec<D> d;
    do {
      for (int a = 0; a < D; ++a) d[a] = u(rng);
    } while (d.squaredNorm() > 1.0);
    x.push_back(c + r * d);
  }
}

// Brute force on plain arrays (fast enough in Debug builds for a few thousand points).
template <int D>
std::vector<double> flat(const std::vector<Vec<D>>& x) {
  std::vector<double> f;
  f.reserve(D * x.size());
  for (const auto& p : x)
    for (int a = 0; a < D; ++a) f.push_back(p[a]);
  return f;
}

template <int D, class Accept>
std::vector<std::uint32_t> brute_force(const std::vector<double>& f, std::size_t i, double radius,
                                       Accept&& accept) {
  std::vector<std::uint32_t> out;
  const std::size_t n = f.size() / D;
  const double* xi = &f[D * i];
  const double r2 = radius * radius;
  for (std::size_t j = 0; j < n; ++j) {
    const double* xj = &f[D * j];
    double d2 = 0.0;
    for (int a = 0; a < D; ++a) d2 += (xi[a] - xj[a]) * (xi[a] - xj[a]);
    if (j != i && d2 < r2 && accept(i, j)) out.push_back(static_cast<std::uint32_t>(j));
  }
  return out;
}

// Builds the list for [first, last) and compares each i's set with the brute force.
template <int D, class Accept>
std::size_t compare(const std::vector<Vec<D>>& x, double radius, std::size_t first, std::size_t last,
                    Accept&& accept, NeighbourList& nl) {
  CellGrid<D> grid;
  grid.build(x, radius);
  nl.build(grid, x, first, last, radius, accept);
  EXPECT_EQ(nl.size(), last - first);
  std::size_t max_count = 0, total = 0;
  const auto f = flat<D>(x);
  for (std::size_t i = first; i < last; ++i) {
    std::vector<std::uint32_t> got(nl.begin(i), nl.end(i));
    const std::size_t n_got = got.size();
    std::sort(got.begin(), got.end());
    EXPECT_EQ(std::adjacent_find(got.begin(), got.end()), got.end()) << "duplicate neighbour of " << i;
    const auto want = brute_force<D>(f, i, radius, accept);
    EXPECT_EQ(got, want) << "neighbours of particle " << i;
    EXPECT_EQ(nl.count(i), n_got);
    max_count = std::max(max_count, n_got);
    total += n_got;
  }
  EXPECT_EQ(nl.total(), total);
  return max_count;
}

const auto kAll = [](std::size_t, std::size_t) { return true; };

TEST(NeighboursCellList, MatchesBruteForceRandom2D) {
  const auto x = random_points<2>(3000, 1.0, 1);
  NeighbourList nl;
  const std::size_t m = compare<2>(x, 0.035, 0, x.size(), kAll, nl);
  EXPECT_GT(m, 5u);
}

TEST(NeighboursCellList, MatchesBruteForceRandom3D) {
  const auto x = random_points<3>(2500, 1.0, 2);
  NeighbourList nl;
  const std::size_t m = compare<3>(x, 0.1, 0, x.size(), kAll, nl);
  EXPECT_GT(m, 5u);
}

// A clump of 400 points within a tenth of the radius overflows the default stride of 64: the
// list must grow (64 -> 512) and search again, and still match.
TEST(NeighboursCellList, ClusteredPointsRegrowTheList2D) {
  auto x = random_points<2>(1200, 1.0, 3);
  add_cluster<2>(x, Vec<2>(0.5, 0.5), 0.004, 400, 4);
  add_cluster<2>(x, Vec<2>(0.02, 0.97), 0.01, 150, 5);  // near a corner of the grid
  NeighbourList nl;
  const std::size_t m = compare<2>(x, 0.04, 0, x.size(), kAll, nl);
  EXPECT_GE(m, 399u);
  // Rebuilding the same object on sparse points (stride stays large) is still right.
  const auto y = random_points<2>(1500, 1.0, 6);
  compare<2>(y, 0.04, 0, y.size(), kAll, nl);
}

TEST(NeighboursCellList, ClusteredPointsRegrowTheList3D) {
  auto x = random_points<3>(1200, 1.0, 7);
  add_cluster<3>(x, Vec<3>(0.3, 0.6, 0.5), 0.01, 300, 8);
  NeighbourList nl;
  nl.set_initial_stride(16);
  const std::size_t m = compare<3>(x, 0.1, 0, x.size(), kAll, nl);
  EXPECT_GE(m, 299u);
}

// A sub-range of queries with a filter, as the solver builds the wall lists: walls [nm, no)
// see only material [0, nm) and images [no, n).
TEST(NeighboursCellList, AcceptFilterAndQueryRange) {
  auto x = random_points<3>(2400, 1.0, 9);
  add_cluster<3>(x, Vec<3>(0.9, 0.1, 0.5), 0.02, 120, 10);
  const std::size_t nm = 1500, no = 2000;
  NeighbourList nl;
  const auto walls = [nm, no](std::size_t, std::size_t j) { return j < nm || j >= no; };
  compare<3>(x, 0.09, nm, no, walls, nl);
  for (std::size_t i = nm; i < no; ++i)
    for (const auto* it = nl.begin(i); it != nl.end(i); ++it) EXPECT_TRUE(*it < nm || *it >= no);
  // A filter depending on i too.
  const auto parity = [](std::size_t i, std::size_t j) { return (i + j) % 2 == 0; };
  compare<3>(x, 0.09, 0, x.size(), parity, nl);
}

// r < radius strictly: on an integer lattice with radius 2 the points at distance exactly 2
// are not neighbours; the interior point has the 8 of its 3x3 block.
TEST(NeighboursCellList, StrictRadiusOnLattice) {
  std::vector<Vec<2>> x;
  for (int a = 0; a < 7; ++a)
    for (int b = 0; b < 7; ++b) x.emplace_back(a, b);
  CellGrid<2> grid;
  grid.build(x, 2.0);
  NeighbourList nl;
  nl.build(grid, x, 0, x.size(), 2.0, kAll);
  EXPECT_EQ(nl.count(3 * 7 + 3), 8u);
  EXPECT_EQ(nl.count(0), 3u);
  compare<2>(x, 2.0, 0, x.size(), kAll, nl);
  compare<2>(x, 2.0 + 1e-9, 0, x.size(), kAll, nl);
  nl.build(grid, x, 0, x.size(), 2.0 + 1e-9, kAll);
  EXPECT_EQ(nl.count(3 * 7 + 3), 12u);
}

// The wall lists skip queries with no accepted point in the cells around them
// (CellGrid::mark / stencil_marked and the query argument of NeighbourList::build): every
// point that has an accepted neighbour must still get its full list.
template <class Grid>
void check_query_skip() {
  if constexpr (requires(Grid g) { g.mark([](std::size_t) { return true; }); }) {
    auto x = random_points<3>(1500, 1.0, 12);
    const std::size_t nm = 300, no = 1200;  // "material" [0, nm) and [no, n), "walls" between
    const double radius = 0.09;
    for (std::size_t j = 0; j < x.size(); ++j)
      if (j < nm || j >= no) x[j] *= 0.4;  // material in one corner: far walls are skipped
    Grid grid;
    grid.build(x, radius);
    const auto material = [nm, no](std::size_t j) { return j < nm || j >= no; };
    grid.mark(material);
    NeighbourList nl;
    nl.build(grid, x, nm, no, radius, [&](std::size_t, std::size_t j) { return material(j); },
             [&](std::size_t w) { return grid.stencil_marked(x[w]); });
    const auto f = flat<3>(x);
    std::size_t skipped = 0, searched = 0;
    for (std::size_t i = nm; i < no; ++i) {
      std::vector<std::uint32_t> got(nl.begin(i), nl.end(i));
      std::sort(got.begin(), got.end());
      EXPECT_EQ(got, brute_force<3>(f, i, radius, [&](std::size_t, std::size_t j) { return material(j); }))
          << "wall " << i;
      if (grid.stencil_marked(x[i])) ++searched; else ++skipped;
    }
    EXPECT_GT(searched, 100u);
    EXPECT_GT(skipped, 100u);
  } else {
    GTEST_SKIP() << "this CellGrid has no query skip";
  }
}

TEST(NeighboursCellList, QuerySkipKeepsEveryNonEmptyList) { check_query_skip<CellGrid<3>>(); }

TEST(NeighboursCellGrid, CellOrderIsAPermutation) {
  const auto x = random_points<3>(1000, 2.0, 11);
  CellGrid<3> grid;
  grid.build(x, 0.3);
  std::vector<std::uint32_t> order = grid.cell_order();
  ASSERT_EQ(order.size(), x.size());
  std::sort(order.begin(), order.end());
  for (std::uint32_t k = 0; k < order.size(); ++k) EXPECT_EQ(order[k], k);
  // Consecutive points of the order lie in non-decreasing cells.
  std::size_t prev = 0;
  for (const auto i : grid.cell_order()) {
    const std::size_t c = grid.cell_index(x[i]);
    EXPECT_GE(c, prev);
    prev = c;
  }
}

TEST(NeighboursCellGrid, DegenerateAndInvalidInput) {
  // All points at one place: one cell, everyone neighbours everyone.
  std::vector<Vec<2>> same(50, Vec<2>(0.3, -0.2));
  CellGrid<2> grid;
  grid.build(same, 0.1);
  NeighbourList nl;
  nl.build(grid, same, 0, same.size(), 0.1, kAll);
  for (std::size_t i = 0; i < same.size(); ++i) EXPECT_EQ(nl.count(i), 49u);
  // Empty input.
  std::vector<Vec<2>> none;
  grid.build(none, 0.1);
  nl.build(grid, none, 0, 0, 0.1, kAll);
  EXPECT_EQ(nl.total(), 0u);
  // An infinite coordinate (a blown-up particle) or a huge domain is reported, not binned.
  // (A NaN is not caught here: cwiseMin/cwiseMax skip it. The solver's watchdog stops a run
  // on a non-finite x_n before the next search, so NaN never reaches the grid from a step.)
  std::vector<Vec<3>> bad(10, Vec<3>::Zero());
  bad[4][1] = std::numeric_limits<double>::infinity();
  CellGrid<3> g3;
  EXPECT_THROW(g3.build(bad, 0.1), std::runtime_error);
  bad[4][1] = 1e6;
  EXPECT_THROW(g3.build(bad, 0.1), std::runtime_error);
}

// The SIMD selection (select_within) against the plain loop: the same entries in the same
// order, the same x_ij and r2 to the bit, for both coordinate layouts (Vec<D> rows, and the
// padded rows of 4 in 3D), list lengths that leave every tail of a vector of 8, and points at
// the radius and beyond it.
template <int D>
void check_selection(int stride_rows) {
  const int n = 400;
  auto x = random_points<D>(n, 1.0, 11 + D);
  x[7] = x[3];  // a point on top of another
  x[8] = x[3];
  x[8][0] += 0.31;  // just beyond the radius from x[3]
  sph::PaddedPoints<D> padded;
  padded.assign(x);
  const sph::Points<D> pts = stride_rows == D ? sph::Points<D>(x) : padded.view();
  ASSERT_EQ(pts.stride, stride_rows);
  std::mt19937 rng(5);
  std::uniform_int_distribution<std::uint32_t> pick(0, n - 1);
  const double r2max = 0.3 * 0.3;
  std::size_t kept_total = 0;
  for (int m = 0; m <= 40; ++m) {
    for (std::uint32_t i : {3u, 100u, 399u}) {
      std::vector<std::uint32_t> idx(m);
      for (auto& j : idx) j = pick(rng);
      if (m > 2) idx[1] = 8, idx[2] = 7;
      const std::size_t room = m + 8;
      std::vector<std::uint32_t> js_a(room, 0), js_b(room, 0);
      std::vector<double> geo_a((D + 1) * room), geo_b((D + 1) * room);
      double* xa[D];
      double* xb[D];
      for (int a = 0; a < D; ++a) xa[a] = geo_a.data() + a * room, xb[a] = geo_b.data() + a * room;
      const int na = sph::select_within<D, true>(pts[i], pts, idx.data(), m, r2max, js_a.data(), xa,
                                                 geo_a.data() + D * room);
      const int nb = sph::select_within_scalar<D, true>(pts[i], pts, idx.data(), m, r2max, js_b.data(), xb,
                                                        geo_b.data() + D * room);
      // The definition: the entries within the radius, in list order.
      std::vector<std::uint32_t> expect;
      for (const auto j : idx)
        if ((x[i] - x[j]).squaredNorm() < r2max) expect.push_back(j);
      ASSERT_EQ(na, static_cast<int>(expect.size())) << "m " << m << " i " << i;
      ASSERT_EQ(nb, na);
      kept_total += na;
      for (int s = 0; s < na; ++s) {
        EXPECT_EQ(js_a[s], expect[s]);
        EXPECT_EQ(js_b[s], expect[s]);
        for (int a = 0; a < D; ++a) {
          EXPECT_EQ(xa[a][s], x[i][a] - x[expect[s]][a]);
          EXPECT_EQ(xb[a][s], xa[a][s]);
        }
        EXPECT_EQ(geo_a[D * room + s], (x[i] - x[expect[s]]).squaredNorm());  // to the bit
        EXPECT_EQ(geo_b[D * room + s], geo_a[D * room + s]);
      }
      // Without geometry: the same indices.
      std::vector<std::uint32_t> js_c(room, 0);
      EXPECT_EQ((sph::select_within<D, false>(pts[i], pts, idx.data(), m, r2max, js_c.data(), nullptr, nullptr)), na);
      for (int s = 0; s < na; ++s) EXPECT_EQ(js_c[s], expect[s]);
    }
  }
  EXPECT_GT(kept_total, 100u);  // the radius keeps a fair share
}
TEST(NeighboursSelect, SimdSelectionKeepsWhatThePlainLoopKeeps2D) { check_selection<2>(2); }
TEST(NeighboursSelect, SimdSelectionKeepsWhatThePlainLoopKeeps3D) { check_selection<3>(3); }
TEST(NeighboursSelect, SimdSelectionKeepsWhatThePlainLoopKeepsPaddedRows3D) { check_selection<3>(4); }

// The pair loop's record transpose: field k of pair s is row js[s]'s entry k, for record
// widths of 8 and 16 and every tail of a vector of 8.
template <int W>
void check_transpose() {
  const int rows = 300;
  sph::Records<W> rec;
  rec.resize(rows);
  ASSERT_EQ(reinterpret_cast<std::uintptr_t>(rec.data()) % 64, 0u);
  for (int j = 0; j < rows; ++j)
    for (int k = 0; k < W; ++k) rec.row(j)[k] = 1000.0 * j + k;
  std::mt19937 rng(3);
  std::uniform_int_distribution<std::uint32_t> pick(0, rows - 1);
  for (int n = 0; n <= 33; ++n) {
    const std::size_t room = n + 8;
    std::vector<std::uint32_t> js(room, 0);  // zeros past n, as select_within leaves them
    for (int s = 0; s < n; ++s) js[s] = pick(rng);
    std::vector<double> out(W * room, -1.0);
    sph::transpose_records<W>(rec.data(), js.data(), n, out.data(), room);
    for (int k = 0; k < W; ++k)
      for (int s = 0; s < n; ++s) ASSERT_EQ(out[k * room + s], 1000.0 * js[s] + k) << "n " << n << " field " << k;
  }
}
TEST(PairLoopRecords, TransposeGivesEachFieldOfThePairs8) { check_transpose<8>(); }
TEST(PairLoopRecords, TransposeGivesEachFieldOfThePairs16) { check_transpose<16>(); }

}  // namespace
