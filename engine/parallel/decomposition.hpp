#pragma once
// The domain decomposition behind the core's Partition hooks (core/partition.hpp): ORB boxes
// (orb.hpp), migration of owned particles at list rebuilds, rebalancing when the load is
// uneven, and the halo plan (Cabana's Halo: built once per neighbour-list rebuild from
// (indices, ranks), then used to refresh the fields each stage of the step changed).
//
// Ownership: a rank owns the material and the walls inside its box. The halo of a rank is
// every particle of another rank (material, wall, or an image of the owner's material across
// a mirror or periodic plane) within the neighbour-list reach of its box, so the neighbour
// lists of its owned particles are those of a serial run, entry for entry (the cell search
// orders candidates by the particles' global keys).
#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "core/particles.hpp"
#include "core/partition.hpp"
#include "parallel/communicator.hpp"
#include "parallel/orb.hpp"
#include "parallel/pack.hpp"

namespace sph::parallel {

// What of an owned particle travels to its new rank, by the kind of the field (the list in
// Particles::for_each_field): 0 the evaluation state (material and walls), 1 the material's
// identity, 2 the material's state (integrator and derived fields); -1 nothing (scratch fields
// are refreshed by the passes).
inline int travel_category(FieldKind kind) {
  switch (kind) {
    case FieldKind::evaluation: return 0;
    case FieldKind::identity: return 1;
    case FieldKind::integrator:
    case FieldKind::derived: return 2;
    case FieldKind::scratch: break;
  }
  return -1;
}

template <class Set, class F>
void for_each_owned_field(Set& P, F&& f) {
  Set::for_each_field(P, [&](const FieldInfo& info, auto& a) {
    if (const int cat = travel_category(info.kind); cat >= 0) f(a, cat);
  });
}

struct DecompositionOptions {
  double rebalance_threshold = 0.10;  // rebalance when max load / mean load - 1 exceeds this
  double wall_weight = 0.05;          // cost of a wall particle relative to a material one
};

template <int D>
class Decomposition final : public Partition<D> {
 public:
  explicit Decomposition(Communicator& comm, DecompositionOptions o = {}) : comm_(comm), opt_(o) {}

  // Every rank holds the whole scene (owned particles; the material's integrator state too
  // with `with_state`, as on a restart): cut it into boxes and keep this rank's share.
  // Collective.
  template <class Set>
  void distribute(Set& P, bool with_state = false) {
    if (P.key.size() != P.n_owned()) P.assign_keys();
    cut(P, /*stride=*/comm_.size(), /*offset=*/comm_.rank());
    redistribute(P, /*material_state=*/with_state, /*all_local=*/true);
    last_imbalance_ = imbalance(P);
    log_.push_back(fmt::format("decomposition: ORB over {} ranks, imbalance {:.1f}%", comm_.size(),
                               100.0 * last_imbalance_));
  }

  bool any(bool local) override { return comm_.any(local); }
  double max(double local) override { return comm_.max(local); }

  void migrate(Particles<D>& P, std::size_t step) override { migrate_fields(P, step); }

  // migrate() for any particle set whose for_each_field extends that of Particles<D>.
  template <class Set>
  void migrate_fields(Set& P, std::size_t step) {
    if (comm_.size() == 1) return;
    const double before = imbalance_after_migration(P);
    bool rebalanced = false;
    // Over the threshold, and clearly worse than the last cut could do (lattice planes can
    // keep a small scene above it: then cutting again at every rebuild would gain nothing).
    if (before > std::max(opt_.rebalance_threshold, last_imbalance_ + 0.5 * opt_.rebalance_threshold)) {
      cut(P, 1, 0);
      rebalanced = true;
    }
    redistribute(P, /*material_state=*/true, /*all_local=*/false);
    if (rebalanced) {
      ++rebalances_;
      last_imbalance_ = imbalance(P);
      log_.push_back(fmt::format("step {}: imbalance {:.1f}% over {:.0f}%, rebalanced (ORB): {:.1f}%",
                                 step, 100.0 * before, 100.0 * opt_.rebalance_threshold,
                                 100.0 * last_imbalance_));
    }
  }

  void build_halo(Particles<D>& P, double reach) override {
    const int me = comm_.rank(), R = comm_.size();
    P.halo_wall_begin = static_cast<std::size_t>(-1);
    to_.clear(); from_.clear(); send_.clear(); send_walls_.clear();
    recv_first_.clear(); recv_walls_first_.clear(); recv_n_.clear(); recv_walls_n_.clear();
    if (R == 1) return;
    // Slightly past the reach: a box distance is never larger than a pair distance.
    const double r2 = (reach * 1.0001) * (reach * 1.0001);
    std::vector<std::vector<std::uint32_t>> idx(R), widx(R);
    const std::size_t n = P.size();
    for (std::size_t j = 0; j < n; ++j) {
      const bool wall = P.is_wall(j);
      for (int r = 0; r < R; ++r)
        if (r != me && orb_.box(r).distance2(P.x[j]) < r2) (wall ? widx : idx)[r].push_back(static_cast<std::uint32_t>(j));
    }
    std::vector<std::vector<double>> send(R);
    for (int r = 0; r < R; ++r) {
      if (idx[r].empty() && widx[r].empty()) continue;
      auto& b = send[r];
      pack(b, static_cast<std::int64_t>(idx[r].size()));
      pack(b, static_cast<std::int64_t>(widx[r].size()));
      for (const auto* list : {&idx[r], &widx[r]})
        for (std::uint32_t j : *list) {
          pack(b, P.x[j]); pack(b, P.v[j]); pack(b, P.rho[j]); pack(b, P.p[j]); pack(b, P.mass[j]);
          pack(b, P.key[j]); pack(b, P.calm[j]);
        }
      to_.push_back(r);
      send_.push_back(std::move(idx[r]));
      send_walls_.push_back(std::move(widx[r]));
    }
    const auto recv = comm_.all_to_all(send);
    std::size_t n_halo = 0, n_halo_walls = 0;
    for (int r = 0; r < R; ++r) {
      if (recv[r].empty()) continue;
      std::int64_t a, b;
      unpack(unpack(recv[r].data(), a), b);
      from_.push_back(r);
      recv_n_.push_back(a);
      recv_walls_n_.push_back(b);
      n_halo += a;
      n_halo_walls += b;
    }
    // Halo material and images first, then the halo walls (P.halo_wall_begin on).
    std::size_t pos = n, wpos = n + n_halo;
    P.resize_all(n + n_halo + n_halo_walls);
    for (std::size_t k = 0; k < from_.size(); ++k) {
      const double* c = recv[from_[k]].data() + 2;
      recv_first_.push_back(pos);
      recv_walls_first_.push_back(wpos);
      for (int part = 0; part < 2; ++part) {
        const std::size_t cnt = part ? recv_walls_n_[k] : recv_n_[k];
        std::size_t& q = part ? wpos : pos;
        for (std::size_t m = 0; m < cnt; ++m, ++q) {
          c = unpack(c, P.x[q]); c = unpack(c, P.v[q]); c = unpack(c, P.rho[q]);
          c = unpack(c, P.p[q]); c = unpack(c, P.mass[q]); c = unpack(c, P.key[q]);
          c = unpack(c, P.calm[q]);
        }
      }
    }
    P.halo_wall_begin = n + n_halo;
    halo_ = n_halo + n_halo_walls;
  }

  void exchange(Particles<D>& P, HaloStage stage) override {
    if (comm_.size() == 1) return;
    const bool walls = stage == HaloStage::walls;
    auto fields = [&](auto&& f, std::size_t j) {
      switch (stage) {
        case HaloStage::positions: f(P.x[j]); f(P.v[j]); f(P.rho[j]); f(P.calm[j]); break;
        case HaloStage::first_pass: f(P.p[j]); f(P.sigma[j]); f(P.grad_rho[j]); break;
        case HaloStage::walls: f(P.rho[j]); f(P.v[j]); f(P.p[j]); f(P.sigma[j]); break;
      }
    };
    std::size_t w = 0;
    fields([&](const auto& v) { w += words<std::decay_t<decltype(v)>>(); }, 0);
    std::vector<std::vector<double>> send(to_.size()), recv(from_.size());
    for (std::size_t k = 0; k < to_.size(); ++k) {
      const auto& list = walls ? send_walls_[k] : send_[k];
      send[k].reserve(list.size() * w);
      for (std::uint32_t j : list) fields([&](const auto& v) { pack(send[k], v); }, j);
    }
    for (std::size_t k = 0; k < from_.size(); ++k) recv[k].resize((walls ? recv_walls_n_[k] : recv_n_[k]) * w);
    comm_.exchange(to_, send, from_, recv);
    for (std::size_t k = 0; k < from_.size(); ++k) {
      const double* c = recv[k].data();
      const std::size_t first = walls ? recv_walls_first_[k] : recv_first_[k];
      const std::size_t cnt = walls ? recv_walls_n_[k] : recv_n_[k];
      for (std::size_t q = first; q < first + cnt; ++q) fields([&](auto& v) { c = unpack(c, v); }, q);
    }
  }

  // max load / mean load - 1 over the ranks (collective).
  double imbalance(const Particles<D>& P) {
    const double l = load(P.n_material, P.n_wall);
    const double mx = comm_.max(l), mean = comm_.sum(l) / comm_.size();
    return mean > 0.0 ? mx / mean - 1.0 : 0.0;
  }
  // The imbalance the current boxes would have once every owned particle moved to the box
  // that holds it now (collective).
  double imbalance_after_migration(const Particles<D>& P) {
    std::vector<double> l(comm_.size(), 0.0);
    for (std::size_t k = 0; k < P.n_owned(); ++k)
      l[orb_.owner(P.x[k])] += k < P.n_material ? 1.0 : opt_.wall_weight;
    comm_.sum(l);
    double mx = 0.0, sum = 0.0;
    for (double x : l) { mx = std::max(mx, x); sum += x; }
    return sum > 0.0 ? mx / (sum / comm_.size()) - 1.0 : 0.0;
  }
  std::vector<std::string> take_log() { return std::exchange(log_, {}); }
  std::size_t halo_particles() const { return halo_; }
  int rebalances() const { return rebalances_; }
  double last_imbalance() const { return last_imbalance_; }
  const OrbTree<D>& tree() const { return orb_; }

 private:
  double load(std::size_t nm, std::size_t nw) const { return double(nm) + opt_.wall_weight * double(nw); }

  // ORB from the owned particles k = offset, offset + stride, ... (collective).
  void cut(const Particles<D>& P, std::size_t stride, std::size_t offset) {
    std::vector<Vec<D>> x;
    std::vector<double> w;
    for (std::size_t k = offset; k < P.n_owned(); k += stride) {
      x.push_back(P.x[k]);
      w.push_back(k < P.n_material ? 1.0 : opt_.wall_weight);
    }
    orb_.build(comm_, x, w);
  }

  // Sends every owned particle to the owner of its box. With all_local, every rank holds the
  // same particles and keeps its own without communication.
  template <class Set>
  void redistribute(Set& P, bool material_state, bool all_local) {
    const int me = comm_.rank(), R = comm_.size();
    const std::size_t nm = P.n_material, no = P.n_owned();
    resize_evaluation(P, no);
    P.ghost_source.clear();
    P.ghost_transform.clear();
    if (material_state)
      for_each_owned_field(P, [&](auto& a, int cat) { if (cat == 2) a.resize(nm); });
    std::vector<int> dest(no);
    for (std::size_t k = 0; k < no; ++k) dest[k] = orb_.owner(P.x[k]);
    auto travels = [&](int cat, bool material) { return cat == 0 || (material && (cat == 1 || material_state)); };
    // Record layout: a material record holds every travelling field, a wall record the
    // evaluation state only; offsets of the fields within a record.
    std::vector<std::size_t> offset;
    std::size_t rec_m = 0, rec_w = 0;
    for_each_owned_field(P, [&](auto& a, int cat) {
      using T = typename std::decay_t<decltype(a)>::value_type;
      offset.push_back(rec_m);
      if (travels(cat, true)) rec_m += words<T>();
      if (travels(cat, false)) rec_w += words<T>();
    });
    std::vector<std::vector<double>> recv(R);
    std::vector<std::size_t> rm(R, 0), rw(R, 0);
    if (!all_local) {
      std::vector<std::vector<double>> send(R);
      std::vector<std::int64_t> cm(R, 0), cw(R, 0);
      for (std::size_t k = 0; k < no; ++k) (k < nm ? cm : cw)[dest[k]]++;
      for (int r = 0; r < R; ++r) {
        if (r == me || cm[r] + cw[r] == 0) continue;
        pack(send[r], cm[r]);
        pack(send[r], cw[r]);
      }
      for (std::size_t k = 0; k < no; ++k) {
        if (dest[k] == me) continue;
        auto& b = send[dest[k]];
        for_each_owned_field(P, [&](auto& a, int cat) { if (travels(cat, k < nm)) pack(b, a[k]); });
      }
      recv = comm_.all_to_all(send);
      for (int r = 0; r < R; ++r) {
        if (recv[r].empty()) continue;
        std::int64_t a, b;
        unpack(unpack(recv[r].data(), a), b);
        rm[r] = a;
        rw[r] = b;
      }
    }
    std::size_t new_m = 0, new_w = 0;
    for (std::size_t k = 0; k < no; ++k)
      if (dest[k] == me) ++(k < nm ? new_m : new_w);
    for (int r = 0; r < R; ++r) { new_m += rm[r]; new_w += rw[r]; }
    std::size_t f = 0;
    for_each_owned_field(P, [&](auto& a, int cat) {
      using T = typename std::decay_t<decltype(a)>::value_type;
      const std::size_t off = offset[f++];
      const bool mat = travels(cat, true), wall = travels(cat, false);
      if (!mat) return;  // material state before the solver exists: left empty
      std::vector<T> out;
      out.reserve(new_m + (wall ? new_w : 0));
      for (std::size_t k = 0; k < nm; ++k)
        if (dest[k] == me) out.push_back(a[k]);
      for (int r = 0; r < R; ++r)
        for (std::size_t m = 0; m < rm[r]; ++m) {
          T v;
          unpack(recv[r].data() + 2 + m * rec_m + off, v);
          out.push_back(v);
        }
      if (wall) {
        for (std::size_t k = nm; k < no; ++k)
          if (dest[k] == me) out.push_back(a[k]);
        for (int r = 0; r < R; ++r)
          for (std::size_t m = 0; m < rw[r]; ++m) {
            T v;
            unpack(recv[r].data() + 2 + rm[r] * rec_m + m * rec_w + off, v);
            out.push_back(v);
          }
      }
      a.swap(out);
    });
    P.n_material = new_m;
    P.n_wall = new_w;
    P.halo_wall_begin = static_cast<std::size_t>(-1);
  }

  Communicator& comm_;
  DecompositionOptions opt_;
  OrbTree<D> orb_;
  // Halo plan of the last build: indices sent to to_[k] (non-walls, walls), and where the
  // particles from from_[k] sit.
  std::vector<int> to_, from_;
  std::vector<std::vector<std::uint32_t>> send_, send_walls_;
  std::vector<std::size_t> recv_first_, recv_walls_first_, recv_n_, recv_walls_n_;
  std::size_t halo_ = 0;
  int rebalances_ = 0;
  double last_imbalance_ = 0.0;
  std::vector<std::string> log_;
};

}  // namespace sph::parallel
