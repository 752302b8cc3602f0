#pragma once
// Run-level collectives of the driver: snapshots gathered on rank 0 in id order, and one
// verdict of the watchdog for all ranks.
#include <algorithm>
#include <cmath>
#include <span>
#include <cstdint>
#include <numeric>
#include <optional>
#include <vector>

#include "core/eos.hpp"
#include "core/particles.hpp"
#include "core/solver.hpp"
#include "parallel/communicator.hpp"
#include "parallel/pack.hpp"

namespace sph::parallel {

// particles.h5 fields in 3D layout (x, y, z; 2D runs have y = 0), sorted by particle id.
struct SnapshotData {
  std::vector<double> pos, vel, rho, p, gam;
};

template <int D>
SnapshotData gather_snapshot(Communicator& comm, const Particles<D>& P, const LinearEos& eos) {
  constexpr int W = 10;  // id, x(3), v(3), rho, p, |gamma_dot|
  std::vector<double> mine;
  mine.reserve(W * P.n_material);
  for (std::size_t i = 0; i < P.n_material; ++i) {
    pack(mine, P.id[i]);
    for (int a = 0; a < 3; ++a) {
      const int src = D == 2 ? (a == 0 ? 0 : a == 2 ? 1 : -1) : a;
      mine.push_back(src < 0 ? 0.0 : P.x_n[i][src]);
    }
    for (int a = 0; a < 3; ++a) {
      const int src = D == 2 ? (a == 0 ? 0 : a == 2 ? 1 : -1) : a;
      mine.push_back(src < 0 ? 0.0 : P.v_n[i][src]);
    }
    mine.push_back(P.rho_n[i]);
    mine.push_back(eos.pressure(P.rho_n[i]));
    mine.push_back(P.strain_rate[i]);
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
  out.pos.reserve(3 * n); out.vel.reserve(3 * n); out.rho.reserve(n); out.p.reserve(n); out.gam.reserve(n);
  for (std::size_t k : order) {
    const double* r = &all[W * k];
    out.pos.insert(out.pos.end(), r + 1, r + 4);
    out.vel.insert(out.vel.end(), r + 4, r + 7);
    out.rho.push_back(r[7]);
    out.p.push_back(r[8]);
    out.gam.push_back(r[9]);
  }
  return out;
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
