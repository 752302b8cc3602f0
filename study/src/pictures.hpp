#pragma once
// Pictures of the flow from a case's particles.h5 for the report: one group per snapshot
// (step_000000123, with its time), positions and velocities of the material particles in the
// flume-aligned frame (x along the slope from the gate, y across, z normal to the bed; 2D runs
// have y = 0). The deposit's thickness over the floor, and the particles seen from the side.
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

namespace study {

struct SnapshotIndex {
  double time = 0;
  std::string group;
};
// The snapshots of particles.h5 in ascending time; empty when the file is missing.
std::vector<SnapshotIndex> list_snapshots(const std::string& file);
// The snapshot nearest to time t (the first of two equally near); nullopt when there is none.
std::optional<SnapshotIndex> nearest_snapshot(const std::vector<SnapshotIndex>& snapshots, double t);

struct ParticleSnapshot {
  double time = 0;
  std::vector<double> pos, vel, rho;  // n x 3, n x 3, n
  std::size_t size() const { return rho.size(); }
};
// nullopt when a dataset is missing or the sizes disagree.
std::optional<ParticleSnapshot> read_snapshot(const std::string& file, const std::string& group);

// The floor unfolded into a plane: a point's distance along the floor from the gate and its
// height above it. On the slope that is (x, z); past the bisector of the kink at the toe, the
// toe plus the distance along the run-out floor (at `slope` above the slope's plane) and the
// height normal to it. A tank (toe infinite) has the flat floor z = 0.
struct Floor {
  double toe = INFINITY;  // m, x of the toe
  double slope = 0.0;     // rad
  std::array<double, 2> unfold(double x, double z) const;
};

// The deposit's thickness on a grid over the unfolded floor, cells `cell` long from x0 to x1
// and width / ny wide (ny = round(width / cell)): the volumes m / rho of the particles in a
// cell over the cell's area (m the mass of one particle as simulated; in plane strain per unit
// width, and a cell's area is its length). A mirror strip of the width (`strips` > 1, the
// strip [0, width / strips]) is reflected about the planes y = k width / strips to the full
// width first. Plane strain: one row (ny = 1), `width` unused.
struct Deposit {
  double x0 = 0, cell = 0;  // m: the first cell's lower x edge, the cell's side
  std::size_t nx = 0, ny = 0;
  std::vector<double> thickness;  // m, ny rows of nx cells, y ascending from y = 0
  double at(std::size_t ix, std::size_t iy) const { return thickness[iy * nx + ix]; }
  double volume() const;  // m3 (m2 per unit width in 2D): the sum of the particle volumes binned
};
Deposit deposit(const ParticleSnapshot& p, const Floor& floor, double mass, double cell, double x0, double x1,
                bool plane_strain, double width, int strips);

// The time of the largest load on row 1 (series.h5 structures/row1/force_boundary, the
// momentum exchange, or /force, the lattice, in a file without it; else the first check
// dam's) and which it is; nullopt without either or without a load above zero.
struct PeakLoad {
  std::string structure;
  double time = 0, force = 0;  // s, N
};
std::optional<PeakLoad> row1_peak(const std::string& series_file);

}  // namespace study
