#pragma once
// Orthogonal recursive bisection (Sec. 2.6, Fig. 3 right): the domain is cut into one box per
// rank, for any number of ranks. A node of R ranks gives floor(R/2) to its lower side and
// cuts its longest axis where the lower side holds that share of the node's weight. The cut
// is found by bisection on the coordinate with global sums, for all nodes of a level at once:
// the points stay distributed, and every rank ends with the same tree.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/types.hpp"
#include "parallel/communicator.hpp"

namespace sph::parallel {

template <int D>
struct Box {
  Vec<D> lo = Vec<D>::Constant(-std::numeric_limits<double>::infinity());
  Vec<D> hi = Vec<D>::Constant(std::numeric_limits<double>::infinity());
  // Squared distance from x to the box (0 inside).
  double distance2(const Vec<D>& x) const {
    double d2 = 0.0;
    for (int a = 0; a < D; ++a) {
      const double d = std::max({lo[a] - x[a], 0.0, x[a] - hi[a]});
      d2 += d * d;
    }
    return d2;
  }
};

template <int D>
class OrbTree {
 public:
  // Cuts for comm.size() ranks from the local points x[k] with weights w[k] (collective).
  void build(Communicator& comm, const std::vector<Vec<D>>& x, const std::vector<double>& w) {
    const int R = comm.size();
    nodes_.assign(1, Node{0, R, -1, 0.0, -1, -1, Box<D>{}});
    std::vector<int> node_of(x.size(), 0);
    std::vector<int> active{0};
    while (!active.empty()) {
      std::vector<int> split;  // active nodes with more than one rank
      for (int n : active)
        if (nodes_[n].r1 - nodes_[n].r0 > 1) split.push_back(n);
      if (split.empty()) break;
      const std::size_t S = split.size();
      std::vector<int> slot(nodes_.size(), -1);
      for (std::size_t s = 0; s < S; ++s) slot[split[s]] = static_cast<int>(s);
      // Extent and weight of each node's points.
      std::vector<double> lo(S * D, std::numeric_limits<double>::infinity()), hi(S * D, -std::numeric_limits<double>::infinity()),
          total(S, 0.0);
      for (std::size_t k = 0; k < x.size(); ++k) {
        const int s = slot[node_of[k]];
        if (s < 0) continue;
        for (int a = 0; a < D; ++a) {
          lo[s * D + a] = std::min(lo[s * D + a], x[k][a]);
          hi[s * D + a] = std::max(hi[s * D + a], x[k][a]);
        }
        total[s] += w[k];
      }
      comm.min(lo);
      comm.max(hi);
      comm.sum(total);
      std::vector<int> axis(S, 0);
      std::vector<double> a_lo(S), a_hi(S), w_lo(S, 0.0), w_hi(S), target(S);
      for (std::size_t s = 0; s < S; ++s) {
        const Node& nd = nodes_[split[s]];
        double best = -1.0;
        for (int a = 0; a < D; ++a) {
          const double e = hi[s * D + a] - lo[s * D + a];
          if (e > best) { best = e; axis[s] = a; }
        }
        if (!(best >= 0.0)) { a_lo[s] = a_hi[s] = 0.0; best = 0.0; }  // a node without points
        else { a_lo[s] = lo[s * D + axis[s]]; a_hi[s] = std::nextafter(hi[s * D + axis[s]], 1e300); }
        w_hi[s] = total[s];
        target[s] = total[s] * double((nd.r1 - nd.r0) / 2) / double(nd.r1 - nd.r0);
      }
      // Bisection: weight below a_lo <= target <= weight below a_hi.
      for (int it = 0; it < 60; ++it) {
        std::vector<double> mid(S), below(S, 0.0);
        for (std::size_t s = 0; s < S; ++s) mid[s] = 0.5 * (a_lo[s] + a_hi[s]);
        for (std::size_t k = 0; k < x.size(); ++k) {
          const int s = slot[node_of[k]];
          if (s >= 0 && x[k][axis[s]] < mid[s]) below[s] += w[k];
        }
        comm.sum(below);
        for (std::size_t s = 0; s < S; ++s) {
          if (below[s] <= target[s]) { a_lo[s] = mid[s]; w_lo[s] = below[s]; }
          else { a_hi[s] = mid[s]; w_hi[s] = below[s]; }
        }
      }
      std::vector<int> next;
      for (std::size_t s = 0; s < S; ++s) {
        const int n = split[s];
        const double cut = target[s] - w_lo[s] <= w_hi[s] - target[s] ? a_lo[s] : a_hi[s];
        const int r0 = nodes_[n].r0, r1 = nodes_[n].r1, rm = r0 + (r1 - r0) / 2;
        Box<D> bl = nodes_[n].box, bh = nodes_[n].box;
        bl.hi[axis[s]] = cut;
        bh.lo[axis[s]] = cut;
        nodes_[n].axis = axis[s];
        nodes_[n].cut = cut;
        nodes_[n].left = static_cast<int>(nodes_.size());
        nodes_.push_back(Node{r0, rm, -1, 0.0, -1, -1, bl});
        nodes_[n].right = static_cast<int>(nodes_.size());
        nodes_.push_back(Node{rm, r1, -1, 0.0, -1, -1, bh});
        next.push_back(nodes_[n].left);
        next.push_back(nodes_[n].right);
      }
      for (std::size_t k = 0; k < x.size(); ++k) {
        const Node& nd = nodes_[node_of[k]];
        if (nd.axis >= 0 && slot[node_of[k]] >= 0) node_of[k] = x[k][nd.axis] < nd.cut ? nd.left : nd.right;
      }
      active = next;
    }
    boxes_.assign(R, Box<D>{});
    for (const Node& nd : nodes_)
      if (nd.r1 - nd.r0 == 1) boxes_[nd.r0] = nd.box;
  }

  int owner(const Vec<D>& x) const {
    int n = 0;
    while (nodes_[n].axis >= 0) n = x[nodes_[n].axis] < nodes_[n].cut ? nodes_[n].left : nodes_[n].right;
    return nodes_[n].r0;
  }
  const Box<D>& box(int r) const { return boxes_[r]; }
  int ranks() const { return static_cast<int>(boxes_.size()); }

 private:
  struct Node {
    int r0, r1;   // ranks [r0, r1)
    int axis;     // -1 for a leaf
    double cut;   // lower side: x[axis] < cut
    int left, right;
    Box<D> box;
  };
  std::vector<Node> nodes_;
  std::vector<Box<D>> boxes_;
};

}  // namespace sph::parallel
