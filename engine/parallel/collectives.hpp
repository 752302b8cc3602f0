#pragma once
// Run-level collectives of the driver: snapshots gathered on rank 0 in id order, and one
// verdict of the watchdog for all ranks.
#include <algorithm>
#include <cmath>
#include <span>
#include <cstdint>
#include <numeric>
#include <optional>
#include <utility>
#include <vector>

#include "core/eos.hpp"
#include "core/particles.hpp"
#include "core/solver.hpp"
#include "parallel/communicator.hpp"
#include "parallel/pack.hpp"

namespace sph::parallel {

// particles.h5 fields in 3D layout (x, y, z; 2D runs have y = 0), with the particle ids.
struct SnapshotData {
  std::vector<std::int64_t> id;
  std::vector<double> pos, vel, rho, p, gam;
};

// This rank's particles, in its own order (for collective writes).
template <int D>
SnapshotData local_snapshot(const Particles<D>& P, const LinearEos& eos) {
  SnapshotData out;
  const std::size_t n = P.n_material;
  out.id.assign(P.id.begin(), P.id.begin() + n);
  out.pos.resize(3 * n); out.vel.resize(3 * n); out.rho.resize(n); out.p.resize(n); out.gam.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) {
      const int src = D == 2 ? (a == 0 ? 0 : a == 2 ? 1 : -1) : a;
      out.pos[3 * i + a] = src < 0 ? 0.0 : P.x_n[i][src];
      out.vel[3 * i + a] = src < 0 ? 0.0 : P.v_n[i][src];
    }
    out.rho[i] = P.rho_n[i];
    out.p[i] = eos.pressure(P.rho_n[i]);
    out.gam[i] = P.strain_rate[i];
  }
  return out;
}

// Every rank's particles on rank 0, sorted by id (empty elsewhere).
template <int D>
SnapshotData gather_snapshot(Communicator& comm, const Particles<D>& P, const LinearEos& eos) {
  constexpr int W = 10;  // id, x(3), v(3), rho, p, |gamma_dot|
  const SnapshotData l = local_snapshot<D>(P, eos);
  std::vector<double> mine;
  mine.reserve(W * l.id.size());
  for (std::size_t i = 0; i < l.id.size(); ++i) {
    pack(mine, l.id[i]);
    mine.insert(mine.end(), &l.pos[3 * i], &l.pos[3 * i] + 3);
    mine.insert(mine.end(), &l.vel[3 * i], &l.vel[3 * i] + 3);
    mine.push_back(l.rho[i]);
    mine.push_back(l.p[i]);
    mine.push_back(l.gam[i]);
  }
  const std::vector<double> all = comm.gather(mine, 0);
  SnapshotData out;
  if (comm.rank() != 0) return out;
  const std::size_t n = all.size() / W;
  std::vector<std::int64_t> id(n);
  for (std::size_t k = 0; k < n; ++k) unpack(&all[W * k], id[k]);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return id[a] < id[b]; });
  for (std::size_t k : order) {
    const double* r = &all[W * k];
    out.id.push_back(id[k]);
    out.pos.insert(out.pos.end(), r + 1, r + 4);
    out.vel.insert(out.vel.end(), r + 4, r + 7);
    out.rho.push_back(r[7]);
    out.p.push_back(r[8]);
    out.gam.push_back(r[9]);
  }
  return out;
}

// This rank's first row and the total, for rows written in rank order (collective).
inline std::pair<std::uint64_t, std::uint64_t> rows_of_rank(Communicator& comm, std::size_t n) {
  std::vector<double> counts(comm.size(), 0.0);
  counts[comm.rank()] = static_cast<double>(n);
  comm.sum(counts);
  double before = 0.0, total = 0.0;
  for (int r = 0; r < comm.size(); ++r) {
    if (r < comm.rank()) before += counts[r];
    total += counts[r];
  }
  return {static_cast<std::uint64_t>(before), static_cast<std::uint64_t>(total)};
}

// The sum of every rank's values, the same bits on any number of ranks and in any order:
// each value is rounded to a multiple of 2^-80 (exact for |x| > 2^-28 with 52 mantissa
// bits) and summed in 128-bit fixed point, which travels as three 43-bit limbs.
inline double exact_sum(Communicator& comm, const double* x, std::size_t n) {
  constexpr double scale = 0x1p80;
  __int128 acc = 0;
  for (std::size_t i = 0; i < n; ++i) acc += static_cast<__int128>(x[i] * scale);
  const bool negative = acc < 0;
  unsigned __int128 u = negative ? -static_cast<unsigned __int128>(acc) : static_cast<unsigned __int128>(acc);
  std::int64_t limb[3];
  for (int k = 0; k < 3; ++k) { limb[k] = static_cast<std::int64_t>(u & ((std::uint64_t(1) << 43) - 1)) * (negative ? -1 : 1); u >>= 43; }
  comm.sum(std::span<std::int64_t>(limb, 3));
  __int128 total = 0;
  for (int k = 2; k >= 0; --k) total = total * (static_cast<__int128>(1) << 43) + limb[k];
  return static_cast<double>(total) / scale;
}

// The failure of the lowest rank that has one, on every rank (collective).
inline std::optional<Failure> agree_on_failure(Communicator& comm, std::optional<Failure> local) {
  if (comm.size() == 1) return local;
  const double first = comm.min(local ? double(comm.rank()) : 1e9);
  if (first > 1e8) return std::nullopt;
  const int root = static_cast<int>(first);
  std::vector<double> head(2, 0.0);
  std::string cause;
  if (comm.rank() == root) {
    head = {double(local->particle), double(local->step)};
    cause = local->cause;
  }
  comm.broadcast(head, root);
  cause = comm.broadcast(cause, root);
  return Failure{static_cast<std::int64_t>(head[0]), static_cast<std::int64_t>(head[1]), cause};
}

}  // namespace sph::parallel
