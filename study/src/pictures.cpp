#include "pictures.hpp"

#include <algorithm>

#include "series.hpp"

namespace study {

std::vector<SnapshotIndex> list_snapshots(const std::string& file) {
  std::vector<SnapshotIndex> out;
  for (const auto& g : list_group(file, "/"))
    if (g.starts_with("step_"))
      if (const auto t = read_attribute(file, g, "time"); t && t->size() == 1) out.push_back({t->front(), g});
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.time < b.time; });
  return out;
}

std::optional<SnapshotIndex> nearest_snapshot(const std::vector<SnapshotIndex>& snapshots, double t) {
  const SnapshotIndex* best = nullptr;
  for (const auto& s : snapshots)
    if (!best || std::abs(s.time - t) < std::abs(best->time - t)) best = &s;
  if (!best) return std::nullopt;
  return *best;
}

std::optional<ParticleSnapshot> read_snapshot(const std::string& file, const std::string& group) {
  const auto t = read_attribute(file, group, "time");
  const auto x = read_matrix(file, group + "/position"), v = read_matrix(file, group + "/velocity");
  const auto rho = read_series(file, group + "/density");
  if (!t || t->size() != 1 || !x || !v || !rho || x->cols != 3 || v->cols != 3 || x->rows != rho->size() ||
      v->rows != rho->size())
    return std::nullopt;
  return ParticleSnapshot{t->front(), x->values, v->values, *rho};
}

std::array<double, 2> Floor::unfold(double x, double z) const {
  const double c = std::cos(slope), s = std::sin(slope), dx = x - toe;
  if (!std::isfinite(toe) || dx * (1.0 + c) + z * s <= 0.0) return {x, z};
  return {toe + dx * c + z * s, -dx * s + z * c};
}

double Deposit::volume() const {
  double v = 0;
  const double area = ny == 1 ? cell : cell * cell;
  for (const double h : thickness) v += h * area;
  return v;
}

Deposit deposit(const ParticleSnapshot& p, const Floor& floor, double mass, double cell, double x0, double x1,
                bool plane_strain, double width, int strips) {
  Deposit d;
  d.x0 = x0;
  d.cell = cell;
  d.nx = static_cast<std::size_t>(std::max(1.0, std::ceil((x1 - x0) / cell - 1e-9)));
  d.ny = plane_strain ? 1 : static_cast<std::size_t>(std::max(1.0, std::round(width / cell)));
  d.thickness.assign(d.nx * d.ny, 0.0);
  const double dy = plane_strain ? 1.0 : width / static_cast<double>(d.ny);  // the cells fit the width
  const double area = plane_strain ? cell : cell * dy;
  const double strip = plane_strain ? 0.0 : width / std::max(1, strips);
  const auto add = [&](double along, double y, double volume) {
    const double fx = std::floor((along - x0) / cell);
    if (fx < 0 || fx >= static_cast<double>(d.nx)) return;
    const std::size_t ix = static_cast<std::size_t>(fx);
    const std::size_t iy = plane_strain ? 0 : std::min(d.ny - 1, static_cast<std::size_t>(std::max(0.0, std::floor(y / dy))));
    d.thickness[iy * d.nx + ix] += volume / area;
  };
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto u = floor.unfold(p.pos[3 * i], p.pos[3 * i + 2]);
    const double volume = mass / p.rho[i], y = p.pos[3 * i + 1];
    if (plane_strain || strips <= 1) {
      add(u[0], y, volume);
      continue;
    }
    for (int k = 0; k < strips; ++k) add(u[0], k * strip + (k % 2 ? strip - y : y), volume);
  }
  return d;
}

std::optional<PeakLoad> row1_peak(const std::string& file) {
  const auto t = read_series(file, "time");
  for (const char* name : {"row1", "dam1"}) {
    // The momentum exchange's load, which the design loads are; the lattice's where it is absent.
    auto f = read_series(file, std::string("structures/") + name + "/force_boundary");
    if (!f) f = read_series(file, std::string("structures/") + name + "/force");
    if (!t || !f || f->empty() || f->size() != t->size()) continue;
    const std::size_t k = static_cast<std::size_t>(std::max_element(f->begin(), f->end()) - f->begin());
    if (!((*f)[k] > 0)) return std::nullopt;
    return PeakLoad{name, (*t)[k], (*f)[k]};
  }
  return std::nullopt;
}

}  // namespace study
