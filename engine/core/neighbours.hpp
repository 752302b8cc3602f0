#pragma once
// Cell-linked-list neighbour search, O(N). Cells have the kernel support 2h as their edge,
// so the neighbours of a particle lie in its own cell and the 3^D around it. The search
// fills a fixed-stride neighbour list (j indices with r_ij < 2h, j != i) for a range of
// particles, which every pass then reads: the pair loop exists once (pair_loop.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "core/types.hpp"

namespace sph {

template <int D>
class CellGrid {
 public:
  // Bins all points in cells of half the interaction radius; the neighbours of a point lie
  // in the 5^D cells around its own (fewer candidates than 3^D cells of the full radius).
  // Cells sit on a lattice anchored at the origin, whatever the points' extent, and with
  // `key` the points of a cell are ordered by it: then the candidates of a point come in the
  // same order whichever subset of the points (one rank's, with its halo) is binned.
  void build(const std::vector<Vec<D>>& x, double radius, const std::vector<std::uint64_t>* key = nullptr) {
    cell_size_ = radius / kPerRadius;
    const std::size_t n = x.size();
    Vec<D> lo = Vec<D>::Constant(1e300), hi = Vec<D>::Constant(-1e300);
    for (std::size_t i = 0; i < n; ++i) {
      lo = lo.cwiseMin(x[i]);
      hi = hi.cwiseMax(x[i]);
    }
    if (n == 0) { lo.setZero(); hi.setZero(); }
    std::size_t ncell = 1;
    for (int a = 0; a < D; ++a) {
      const double extent = hi[a] - lo[a];
      if (!(extent < 1e6 * cell_size_) || !(std::abs(lo[a]) < 1e9 * cell_size_))
        throw std::runtime_error("cell grid: domain too large or not finite");
      origin_[a] = lattice(lo[a]);
      dims_[a] = static_cast<int>(lattice(hi[a]) - origin_[a]) + 1;
      ncell *= static_cast<std::size_t>(dims_[a]);
    }
    cell_of_.resize(n);
    cell_start_.assign(ncell + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
      cell_of_[i] = static_cast<std::uint32_t>(cell_index(x[i]));
      ++cell_start_[cell_of_[i] + 1];
    }
    for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
    sorted_.resize(n);
    std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) sorted_[fill[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
    if (key) {
      const auto& k = *key;
#pragma omp parallel for schedule(static)
      for (std::size_t c = 0; c < ncell; ++c)
        std::sort(sorted_.begin() + cell_start_[c], sorted_.begin() + cell_start_[c + 1],
                  [&](std::uint32_t a, std::uint32_t b) { return k[a] < k[b]; });
    }
    marked_.clear();
  }

  std::size_t cell_index(const Vec<D>& xi) const {
    std::size_t c = 0;
    for (int a = D - 1; a >= 0; --a)
      c = c * static_cast<std::size_t>(dims_[a]) + static_cast<std::size_t>(coord(xi, a));
    return c;
  }

  // Calls f(j) for every point j in the cells within the interaction radius of xi's cell.
  template <class F>
  void for_each_candidate(const Vec<D>& xi, F&& f) const {
    for_each_row(xi, [&](std::size_t c0, std::size_t c1) {
      for (std::uint32_t s = cell_start_[c0]; s < cell_start_[c1 + 1]; ++s) f(sorted_[s]);
    });
  }

  // Marks the cells that hold a point i with flag(i); then stencil_marked(x) tells whether
  // any cell around x is marked (to skip points with nothing of interest nearby).
  template <class Flag>
  void mark(Flag&& flag) {
    marked_.assign(cell_start_.size() - 1, 0);
    for (std::size_t i = 0; i < cell_of_.size(); ++i)
      if (flag(i)) marked_[cell_of_[i]] = 1;
  }
  bool stencil_marked(const Vec<D>& xi) const {
    bool any = false;
    for_each_row(xi, [&](std::size_t c0, std::size_t c1) {
      for (std::size_t c = c0; c <= c1 && !any; ++c) any = marked_[c];
    });
    return any;
  }

  // Points in cell order: a permutation that makes memory access local.
  const std::vector<std::uint32_t>& cell_order() const { return sorted_; }

 private:
  static constexpr int kPerRadius = 2;

  std::int64_t lattice(double xa) const { return static_cast<std::int64_t>(std::floor(xa / cell_size_)); }
  int coord(const Vec<D>& xi, int a) const {
    return static_cast<int>(std::clamp<std::int64_t>(lattice(xi[a]) - origin_[a], 0, dims_[a] - 1));
  }

  // Calls row(c0, c1) for each run of contiguous cells [c0, c1] of the stencil.
  template <class Row>
  void for_each_row(const Vec<D>& xi, Row&& row) const {
    constexpr int R = kPerRadius;
    std::array<int, D> k;
    for (int a = 0; a < D; ++a) k[a] = coord(xi, a);
    const int x0 = std::max(k[0] - R, 0), x1 = std::min(k[0] + R, dims_[0] - 1);
    if constexpr (D == 2) {
      for (int b = std::max(k[1] - R, 0); b <= std::min(k[1] + R, dims_[1] - 1); ++b) {
        const std::size_t base = static_cast<std::size_t>(b) * dims_[0];
        row(base + x0, base + x1);
      }
    } else {
      for (int c = std::max(k[2] - R, 0); c <= std::min(k[2] + R, dims_[2] - 1); ++c)
        for (int b = std::max(k[1] - R, 0); b <= std::min(k[1] + R, dims_[1] - 1); ++b) {
          const std::size_t base = (static_cast<std::size_t>(c) * dims_[1] + b) * dims_[0];
          row(base + x0, base + x1);
        }
    }
  }

  double cell_size_ = 1.0;
  std::array<std::int64_t, D> origin_{};
  std::array<int, D> dims_{};
  std::vector<std::uint32_t> cell_of_;
  std::vector<std::uint32_t> cell_start_;
  std::vector<std::uint32_t> sorted_;
  std::vector<char> marked_;
};

// Neighbour lists of the particles i in [first, last): j indices (any j) with
// |x_i - x_j| < radius, j != i, for which accept(i, j) holds.
class NeighbourList {
 public:
  std::size_t count(std::size_t i) const { return count_[i - first_]; }
  const std::uint32_t* begin(std::size_t i) const { return &list_[(i - first_) * stride_]; }
  const std::uint32_t* end(std::size_t i) const { return begin(i) + count_[i - first_]; }
  std::size_t size() const { return count_.size(); }
  std::size_t stride() const { return stride_; }  // no list is longer
  std::size_t total() const {
    std::size_t s = 0;
    for (auto c : count_) s += c;
    return s;
  }

  template <int D, class Accept>
  void build(const CellGrid<D>& grid, const std::vector<Vec<D>>& x, std::size_t first,
             std::size_t last, double radius, Accept&& accept) {
    build(grid, x, first, last, radius, accept, [](std::size_t) { return true; });
  }

  // As above; particles i with query(i) false get an empty list without a search.
  template <int D, class Accept, class Query>
  void build(const CellGrid<D>& grid, const std::vector<Vec<D>>& x, std::size_t first,
             std::size_t last, double radius, Accept&& accept, Query&& query) {
    const double r2max = radius * radius;
    first_ = first;
    const std::size_t n_query = last - first;
    count_.assign(n_query, 0);
    for (;;) {
      list_.resize(n_query * stride_);
      bool overflow = false;
#pragma omp parallel for schedule(dynamic, 256) reduction(|| : overflow)
      for (std::size_t q = 0; q < n_query; ++q) {
        const std::size_t i = first + q;
        std::uint32_t c = 0;
        std::uint32_t* out = &list_[q * stride_];
        if (!query(i)) { count_[q] = 0; continue; }
        const Vec<D> xi = x[i];
        const std::uint32_t cap = static_cast<std::uint32_t>(stride_);
        grid.for_each_candidate(xi, [&](std::uint32_t j) {
          if (j == i) return;
          const double r2 = (xi - x[j]).squaredNorm();
          if (r2 < r2max && accept(i, j)) {
            if (c < cap) out[c] = j;
            ++c;
          }
        });
        if (c > cap) overflow = true;
        count_[q] = std::min(c, cap);
      }
      if (!overflow) return;
      stride_ *= 2;  // a dense clump: grow the lists and search again
    }
  }

  void set_initial_stride(std::size_t s) { stride_ = s; }

 private:
  std::size_t stride_ = 64;
  std::size_t first_ = 0;
  std::vector<std::uint32_t> count_;
  std::vector<std::uint32_t> list_;
};

}  // namespace sph
