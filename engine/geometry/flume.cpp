#include "geometry/flume.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "geometry/jitter.hpp"

namespace sph {

namespace {

double deg(double a) { return a * std::numbers::pi / 180.0; }

struct Interval {
  double lo, hi;
};

// Sorted, merged, without empty pieces.
std::vector<Interval> merged(std::vector<Interval> v, double tol) {
  std::erase_if(v, [&](const Interval& i) { return i.hi - i.lo <= tol; });
  std::sort(v.begin(), v.end(), [](const Interval& a, const Interval& b) { return a.lo < b.lo; });
  std::vector<Interval> out;
  for (const Interval& i : v)
    if (!out.empty() && i.lo <= out.back().hi + tol) out.back().hi = std::max(out.back().hi, i.hi);
    else out.push_back(i);
  return out;
}

// The baffles of one row across the flume, clipped to [0, W].
std::vector<Interval> row_cover(const BaffleRowConfig& r, double W) {
  std::vector<Interval> v;
  for (const double c : r.centres) v.push_back({std::max(0.0, c - r.width / 2), std::min(W, c + r.width / 2)});
  return v;
}

// Whether reflecting the strip [0, W/k] about the planes y = m W/k rebuilds the row exactly.
bool reproduces(const std::vector<Interval>& cover, double W, int k, double tol) {
  const double s = W / k;
  std::vector<Interval> strip;
  for (const Interval& i : cover) strip.push_back({std::max(i.lo, 0.0), std::min(i.hi, s)});
  std::vector<Interval> unfolded;
  for (int m = 0; m < k; ++m)
    for (const Interval& i : strip)
      unfolded.push_back(m % 2 == 0 ? Interval{m * s + i.lo, m * s + i.hi}
                                    : Interval{(m + 1) * s - i.hi, (m + 1) * s - i.lo});
  const auto a = merged(unfolded, tol), b = merged(cover, tol);
  if (a.size() != b.size()) return false;
  for (std::size_t j = 0; j < a.size(); ++j)
    if (std::abs(a[j].lo - b[j].lo) > tol || std::abs(a[j].hi - b[j].hi) > tol) return false;
  return true;
}

// y folded into the strip [0, s] by the mirrors at multiples of s.
double fold(double y, double s) {
  double t = std::fmod(y, 2 * s);
  if (t < 0) t += 2 * s;
  return t > s ? 2 * s - t : t;
}

// The lattice spacing across a strip of width w: the nearest to dx that fits a whole number.
double spacing_across(double w, double dx) { return w / std::max(1.0, std::round(w / dx)); }

}  // namespace

std::string ModelPlan::name() const {
  switch (kind) {
    case ModelKind::plane_strain: return "2d";
    case ModelKind::strip: return "strip";
    case ModelKind::full: return "full";
  }
  return "full";
}

namespace {

// The width model: plane strain, a mirror strip or the full width.
ModelPlan plan_width(const Scene& s) {
  const FlumeConfig& f = s.flume;
  const double W = f.width, dx = s.resolution.dx;
  ModelPlan plan;
  plan.width = W;
  if (s.run.dimension == 2) {
    plan.kind = ModelKind::plane_strain;
    plan.width = 0.0;
    plan.reason = "run.dimension = 2: plane strain, forced";
    return plan;
  }
  // Each free-slip wall is a mirror, and a mirror image is not mirrored again in the other
  // wall: the flume must be as wide as the neighbour lists reach, or a particle misses the
  // neighbours that images of images would be (the strip below keeps its own, wider, bound).
  const double reach = (2.0 + SolverParameters{}.skin) * s.resolution.h_factor * dx;
  if (f.walls != WallKind::no_slip && W < reach && (s.run.model == ModelChoice::full || s.baffles.size()))
    throw InputError(fmt::format("{}: flume.width = {}: expected at least {:.4g} (m) at dx = {}: with "
                                 "mirror (free-slip or Coulomb) walls a 3D flume must be as wide as the neighbour lists "
                                 "reach (2.15 h; images of images are not made)", s.name, W, reach, dx));
  if (s.run.model == ModelChoice::full) {
    plan.reason = "model = \"full\": the full width, forced";
    return plan;
  }
  if (f.walls != WallKind::free_slip) {
    plan.reason = fmt::format("{} side walls: the flow varies across the width, full width",
                              f.walls == WallKind::coulomb ? "Coulomb" : "no-slip");
    return plan;
  }
  if (s.baffles.empty()) {
    plan.kind = ModelKind::plane_strain;
    plan.width = 0.0;
    plan.reason = "no baffles, check dams span the width and the walls are free-slip: the flow "
                  "is uniform across the width, plane strain";
    return plan;
  }
  // The narrowest strip [0, W/k] between mirror planes that rebuilds every row by reflection.
  // It must hold 2 particles, and be at least as wide as the virtual-particle layers reach
  // (images of images across one strip are not made).
  const double h = s.resolution.h_factor * dx;
  const int layers = boundary_layers(s);
  // Layouts that differ by less than a hundredth of a spacing discretise alike (centres
  // written as 0.0333 for W/6).
  const double tol = 1e-2 * dx;
  int best = 1;
  for (int k = 2; W / k >= 2 * dx; ++k) {
    const double sw = W / k, dy = spacing_across(sw, dx);
    if (sw < layers * dy || sw < 0.5 * (2.0 + SolverParameters{}.skin) * h) continue;
    bool ok = true;
    for (const BaffleRowConfig& r : s.baffles) ok = ok && reproduces(row_cover(r, W), W, k, tol);
    if (ok) best = k;
  }
  if (best == 1) {
    plan.reason = "the baffle layout has no mirror strip narrower than the width at this dx: "
                  "full width";
    return plan;
  }
  plan.kind = ModelKind::strip;
  plan.strips = best;
  plan.width = W / best;
  plan.width_fraction = 1.0 / best;
  plan.reason = fmt::format("the baffle layout is mirror-symmetric about y = m W/{}: a strip of "
                            "1/{} of the width ({:.4g} m) between mirror planes rebuilds it",
                            best, best, plan.width);
  return plan;
}

}  // namespace

double crop_margin(const Scene& s) {
  return std::max(s.run.crop_margin, 8.0 * s.resolution.h_factor * s.resolution.dx);
}

ModelPlan plan_model(const Scene& s) {
  ModelPlan plan = plan_width(s);
  const FlumeConfig& f = s.flume;
  plan.domain_end = f.length + f.runout_length;
  if (s.run.measure_runout) {
    plan.crop_reason = fmt::format("the whole flume, to the end of the run-out region at {:.4g} m "
                                   "(run.measure_runout = true)", plan.domain_end);
    return plan;
  }
  if (s.run.model == ModelChoice::full) {
    plan.crop_reason = "not cropped: model = \"full\" keeps the whole flume";
    return plan;
  }
  // The last thing measured along the flume, and what it is.
  double last = 0.0;
  std::string what = "the gate";
  auto consider = [&](double x, const std::string& name) {
    if (x > last) { last = x; what = name; }
  };
  for (std::size_t r = 0; r < s.baffles.size(); ++r)
    consider(s.baffles[r].distance + s.baffles[r].thickness, fmt::format("baffle row {}", r + 1));
  for (std::size_t m = 0; m < s.check_dams.size(); ++m)
    consider(s.check_dams[m].distance + s.check_dams[m].thickness, fmt::format("check dam {}", m + 1));
  for (const GaugeConfig& g : s.gauges) consider(g.distance, "gauge " + g.name);
  for (const FlowPlaneConfig& p : s.flow_planes) consider(p.distance, "flow plane " + p.name);
  const double margin = crop_margin(s), end = last + margin;
  if (end >= plan.domain_end) {
    plan.crop_reason = fmt::format("not cropped: {} at {:.4g} m is within the margin {:.3g} m of "
                                   "the domain's end", what, last, margin);
    return plan;
  }
  plan.cropped = true;
  plan.domain_end = end;
  plan.crop_reason = fmt::format("run.measure_runout = false: cropped at {:.4g} m from the gate, "
                                 "{:.3g} m (run.crop_margin, at least 8h) past the last thing measured "
                                 "({} at {:.4g} m); no run-out, and what passes the crop leaves the domain",
                                 end, margin, what, last);
  return plan;
}

template <int D>
Domain<D> build_flume(const Scene& s, FlumeLayout<D>& layout) {
  const FlumeConfig& f = s.flume;
  const ContainerConfig& box = s.container;
  const ModelPlan plan = plan_model(s);
  if (D == 2 && plan.kind != ModelKind::plane_strain)
    throw std::logic_error("build_flume<2> for a 3D model");
  if (D == 3 && plan.kind == ModelKind::plane_strain)
    throw std::logic_error("build_flume<3> for a plane-strain model");
  const double dx = s.resolution.dx, th = deg(f.slope), W = f.width;
  const double cs = std::cos(th), sn = std::sin(th), tn = std::tan(th);
  const double L = f.length, Lc = box.length;
  // The run-out region simulated: negative when the crop falls on the slope.
  const double R = plan.domain_end - L;
  const int layers = boundary_layers(s);
  const double e = layers * dx;
  const double sw = plan.width;                        // simulated width (3D)
  const long ny = D == 3 ? std::lround(sw / spacing_across(sw, dx)) : 1;
  const double dy = D == 3 ? sw / ny : 1.0;
  const double ey = layers * dy;
  const bool mirror_walls = f.walls != WallKind::no_slip;  // free-slip or Coulomb: mirrors
  const bool coulomb = f.floor == WallKind::coulomb;

  Domain<D> d;
  d.params = solver_parameters(s);
  d.gravity = gravity_vector<D>(s.gravity);
  const Vec<D> toe = to_solver<D>({L, 0.0, 0.0});
  d.datum = toe;  // E_P from the elevation of the run-out floor, the flume's lowest level
  layout.plan = plan;
  layout.slope = th;
  layout.toe = L;
  layout.extensive_scale = D == 2 ? W : W / sw;
  const LinearEos eos{d.params.sound_speed, d.params.rho0};
  const double rho0 = d.params.rho0, g = s.gravity.g;
  Particles<D>& P = d.particles;
  auto point = [](double x, double y, double z) { return to_solver<D>({x, y, z}); };
  const double cell_y = D == 3 ? dy : 1.0;

  // Material: the container's trapezoid below z = z_gate + x tan(slope), x in [-Lc, 0] (a
  // triangle when the container is longer than the volume needs). Hydrostatic from the
  // horizontal surface: p = rho0 g (elevation of the surface - elevation), at the EOS density.
  const double area = box.volume / W;  // the section's area, m2
  const double z_gate = tn * Lc * Lc / 2 <= area || tn == 0.0 ? (area + tn * Lc * Lc / 2) / Lc
                                                               : std::sqrt(2 * tn * area);
  {
    const long nx = std::max(1L, std::lround(Lc / dx));
    const double sx = Lc / nx;
    std::int64_t id = 0;
    for (long i = 0; i < nx; ++i) {
      const double xc = -Lc + (i + 0.5) * sx;
      const double zs = z_gate + xc * tn;
      for (long k = 0; (k + 0.5) * dx < zs; ++k) {
        const double zc = (k + 0.5) * dx;
        const double p = rho0 * g * ((z_gate - zc) * cs + xc * sn);
        for (long j = 0; j < ny; ++j) {
          P.x.push_back(point(xc, (j + 0.5) * dy, zc));
          P.v.push_back(Vec<D>::Zero());
          P.p.push_back(p);
          P.rho.push_back(eos.density(p));
          P.mass.push_back(rho0 * sx * cell_y * dx);
          P.id.push_back(id++);
        }
      }
    }
  }
  P.n_material = P.x.size();
  jitter_material(P, s.resolution.jitter, dx, static_cast<std::uint64_t>(s.resolution.seed));
  auto add_wall = [&](const Vec<D>& x, double mass) {
    P.x.push_back(x);
    P.v.push_back(Vec<D>::Zero());
    P.rho.push_back(rho0);
    P.p.push_back(0.0);
    P.mass.push_back(mass);
  };

  auto unit = [](double x, double y, double z) { return to_solver<D>({x, y, z}); };
  const double bx = 1.0 + cs, bz = sn;  // normal to the kink's bisector, towards the run-out
  const Vec<D> bisector = unit(bx, 0, bz) / std::hypot(bx, bz);
  const Vec<D> slope_normal = unit(0, 0, 1), runout_normal = unit(-sn, 0, cs);
  // A Coulomb floor is two mirrors with friction (CoulombTraction, as in a [tank]), each
  // imaging the material on its side of the kink's bisector.
  // Their images leave a wedge under the kink empty (between the bisector's two reflections,
  // 180 - 2 x 77 = 52 deg at 26 deg), too narrow to matter: half a spacing above the kink it
  // holds 0.2% of the kernel (FlumeGeometry.CoulombFloorIsTwoMirrors...).
  std::vector<ImageGenerator<D>> floor_mirrors;
  if (coulomb) {
    floor_mirrors.push_back(ImageGenerator<D>::mirror(point(0, 0, 0), slope_normal, 2).bounded(toe, -bisector));
    floor_mirrors.push_back(ImageGenerator<D>::mirror(toe, runout_normal, 2).bounded(toe, bisector));
    for (ImageGenerator<D>& g : floor_mirrors) g.friction = std::tan(deg(f.floor_friction_angle));
  }

  // Floor and (no-slip) side walls: two lattices, one aligned with the slope and one with the
  // run-out floor, split by the bisector of the kink so that they neither overlap nor leave a
  // gap wider than a spacing below it. Under a Coulomb floor only the no-slip side walls
  // reach below it.
  {
    const double side_height = std::max(f.wall_height, z_gate) + e;
    const long nz_wall = mirror_walls ? 0 : std::lround(std::ceil(side_height / dx));
    const long j0 = D == 3 ? -layers : 0, j1 = D == 3 ? ny + layers : 1;
    auto keep = [&](double y, double n) {
      const bool side_wall = D == 3 && !mirror_walls && (y < 0.0 || y > sw);
      return side_wall || (n < 0.0 && !coulomb);
    };
    const double mass = rho0 * dx * cell_y * dx;
    // Below the kink the two lattices meet at the bisector; a run-out point closer than
    // 0.6 dx to a slope point there would double the wall.
    const double bnorm = std::hypot(bx, bz);
    std::vector<Vec<D>> seam;
    auto near_seam = [&](double x, double z) { return std::abs(((x - L) * bx + z * bz) / bnorm) < dx; };
    const long i0 = -std::lround(std::ceil((Lc + e) / dx));
    const long i1 = std::lround(std::ceil((std::min(L, plan.domain_end) + e) / dx));
    for (long i = i0; i < i1; ++i)
      for (long j = j0; j < j1; ++j)
        for (long k = -layers; k < nz_wall; ++k) {
          const double x = (i + 0.5) * dx, y = (j + 0.5) * dy, z = (k + 0.5) * dx;
          if ((x - L) * bx + z * bz > 0.0 || !keep(y, z)) continue;
          add_wall(point(x, y, z), mass);
          if (near_seam(x, z)) seam.push_back(point(x, y, z));
        }
    const long r1 = R + e > 0.0 ? std::lround(std::ceil((R + e) / dx)) : -layers;
    for (long i = -layers; i < r1; ++i)
      for (long j = j0; j < j1; ++j)
        for (long k = -layers; k < nz_wall; ++k) {
          const double a = (i + 0.5) * dx, y = (j + 0.5) * dy, n = (k + 0.5) * dx;
          const double x = L + a * cs - n * sn, z = a * sn + n * cs;
          if ((x - L) * bx + z * bz <= 0.0 || !keep(y, n)) continue;
          const Vec<D> q = point(x, y, z);
          if (near_seam(x, z) && std::any_of(seam.begin(), seam.end(), [&](const Vec<D>& o) {
                return (o - q).norm() < 0.6 * dx;
              }))
            continue;
          add_wall(q, mass);
        }
  }

  // Structures: each a box on its own lattice, fitted to its faces. On a Coulomb floor a
  // structure reaches the virtual-particle depth below it: its own mirror image, since the
  // floor's images are made of material only.
  auto fitted = [&](double length) {
    const long n = std::max(1L, std::lround(length / dx));
    return std::pair{n, length / n};
  };
  auto below_floor = [&](double sz) { return coulomb ? -std::lround(std::ceil(e / sz - 1e-9)) : 0L; };
  const std::size_t walls_start = P.n_material;
  auto begin_piece = [&]() {
    StructurePiece<D> piece;
    piece.wall_begin = P.x.size() - walls_start;
    return piece;
  };
  // The pressure lattice: 10 points up the face, and across the whole face [y0, y1] one per
  // spacing (at least 2), each standing for its cell of the face. A piece cut by a mirror
  // or a wall keeps the points whose cells reach into its part [a, b], each for the part of
  // its cell inside: a half baffle is then measured at the points of the whole one, and the
  // strip's load is the full width's to the quadrature (a point on the mirror counts half).
  auto face_lattice = [&](StructurePiece<D>& piece, double x, double y0, double y1, double a, double b,
                          double height) {
    const int nz = 10;
    const long nyp = D == 3 ? std::max(2L, std::lround(std::ceil((y1 - y0) / dx - 1e-9))) : 1;
    const double cell = (y1 - y0) / nyp;
    for (long j = 0; j < nyp; ++j) {
      const double lo = y0 + j * cell, hi = lo + cell;
      const double inside = D == 3 ? std::min(hi, b) - std::max(lo, a) : 1.0;
      if (inside <= 1e-9 * cell) continue;
      for (int k = 0; k < nz; ++k) {
        piece.lattice.push_back(point(x, lo + 0.5 * cell, (k + 0.5) * height / nz));
        piece.point_area.push_back(inside * height / nz);
      }
    }
    const double width = D == 3 ? std::min(b, y1) - std::max(a, y0) : 1.0;
    for (int k = 0; k < nz; ++k) {
      piece.centre_line.push_back(point(x, 0.5 * (y0 + y1), (k + 0.5) * height / nz));
      piece.centre_area.push_back(width * height / nz);
    }
  };
  // Footprints: the floor's virtual particles under a structure carry its load too (a fluid
  // particle in the corner pushes on them along the kernel's diagonal), so they join its
  // range below: x0 < x < x1, below the floor, and (3D) y under the piece's own part [a, b]
  // or under its reflection across a mirror the piece reaches over. The exchange counts no
  // images (WallReactionPass), so the floor under a far-side copy carries the image
  // material's push on the floor under the piece, as the copy itself does for the structure;
  // the floor between the piece and a copy is no part of either.
  struct Footprint {
    double x0, x1;
    std::vector<Interval> y;
  };
  std::vector<Footprint> footprints;
  const std::size_t floor_end = P.x.size();
  const bool mirror_lo = mirror_walls, mirror_hi = mirror_walls || sw < W;
  auto finish_piece = [&](StructurePiece<D>& piece, const Vec<D>& lo, const Vec<D>& hi) {
    piece.wall_end = P.x.size() - walls_start;
    Footprint fp{lo[0], hi[0], {}};
    if constexpr (D == 3) {
      const double a = lo[1], b = hi[1];
      fp.y.push_back({a, b});
      if (mirror_lo) fp.y.push_back({-b, -a});
      if (mirror_hi) fp.y.push_back({2 * sw - b, 2 * sw - a});
    }
    footprints.push_back(std::move(fp));
    d.solids.push_back({lo, hi});
    layout.pieces.push_back(std::move(piece));
  };
  auto under = [&](const Footprint& fp, const Vec<D>& x) {
    if (!(x[0] > fp.x0 && x[0] < fp.x1)) return false;
    if constexpr (D == 3)
      return std::any_of(fp.y.begin(), fp.y.end(), [&](const Interval& i) { return x[1] >= i.lo && x[1] <= i.hi; });
    return true;
  };

  for (std::size_t r = 0; r < s.baffles.size(); ++r) {
    const BaffleRowConfig& row = s.baffles[r];
    const auto [nxl, sx] = fitted(row.thickness);
    const auto [nzl, sz] = fitted(row.height);
    const auto [nyl, syl] = fitted(row.width);
    // Pieces: the baffles that reach into the simulated strip (0, sw).
    std::vector<std::size_t> piece_of;  // per centre, or npos
    std::vector<Interval> piece_y;
    const std::size_t first_piece = layout.pieces.size();
    for (const double c : row.centres) {
      const double y0 = c - row.width / 2, y1 = c + row.width / 2;
      const double a = std::max(y0, 0.0), b = std::min(y1, sw);
      if (b - a <= 1e-9 * dx) continue;
      StructurePiece<D> piece = begin_piece();
      const double mass = rho0 * sx * syl * sz;
      for (long i = 0; i < nxl; ++i)
        for (long k = below_floor(sz); k < nzl; ++k)
          for (long j = 0; j < nyl; ++j) {
            const double x = row.distance + (i + 0.5) * sx, z = (k + 0.5) * sz;
            const double y = y0 + (j + 0.5) * syl;
            if (y < 0.0 || y > sw) continue;  // beyond a mirror: made by reflection below
            add_wall(point(x, y, z), mass);
            // Reflections across the mirrors the kernel reaches over: the walls (when
            // free-slip) and the strip's far side.
            if (mirror_lo && y < ey && y > 1e-12) add_wall(point(x, -y, z), mass);
            if (mirror_hi && y > sw - ey && sw - y > 1e-12) add_wall(point(x, 2 * sw - y, z), mass);
          }
      face_lattice(piece, row.distance, y0, y1, a, b, row.height);
      finish_piece(piece, point(row.distance, a, 0.0), point(row.distance + row.thickness, b, row.height));
      piece_y.push_back({a, b});
    }
    RowReport rr{fmt::format("row{}", r + 1), {}};
    for (std::size_t b = 0; b < row.centres.size(); ++b) {
      const double c = row.centres[b];
      const double t = fold(c, sw);
      std::size_t found = piece_y.size();
      for (std::size_t q = 0; q < piece_y.size(); ++q)
        if (t >= piece_y[q].lo - 1e-9 && t <= piece_y[q].hi + 1e-9) found = q;
      if (found == piece_y.size())
        throw std::logic_error(fmt::format("flume: baffle row{}.b{} has no simulated piece", r + 1, b + 1));
      const double physical = std::min(W, c + row.width / 2) - std::max(0.0, c - row.width / 2);
      rr.structures.push_back(layout.structures.size());
      layout.structures.push_back({fmt::format("row{}.b{}", r + 1, b + 1), first_piece + found,
                                   physical / (piece_y[found].hi - piece_y[found].lo)});
    }
    layout.rows.push_back(std::move(rr));
  }

  for (std::size_t m = 0; m < s.check_dams.size(); ++m) {
    const CheckDamConfig& dam = s.check_dams[m];
    const auto [nxl, sx] = fitted(dam.thickness);
    const auto [nzl, sz] = fitted(dam.height);
    StructurePiece<D> piece = begin_piece();
    // Across: the floor's lattice, under the mirrors too when the walls are free-slip.
    const long j0 = D == 3 && mirror_walls ? -layers : 0, j1 = D == 3 && mirror_walls ? ny + layers : ny;
    for (long i = 0; i < nxl; ++i)
      for (long k = below_floor(sz); k < nzl; ++k)
        for (long j = j0; j < j1; ++j)
          add_wall(point(dam.distance + (i + 0.5) * sx, (j + 0.5) * dy, (k + 0.5) * sz),
                   rho0 * sx * cell_y * sz);
    face_lattice(piece, dam.distance, 0.0, sw, 0.0, sw, dam.height);
    finish_piece(piece, point(dam.distance, 0.0, 0.0), point(dam.distance + dam.thickness, sw, dam.height));
    layout.structures.push_back({fmt::format("dam{}", m + 1), layout.pieces.size() - 1,
                                 layout.extensive_scale});
  }

  // Regroup the walls: the floor outside the footprints, then each piece followed by the
  // floor under it, so that every piece is one contiguous range.
  {
    const std::size_t n_floor = floor_end - walls_start;
    std::vector<int> owner(n_floor, -1);
    for (std::size_t k = 0; k < n_floor; ++k) {
      const Vec<D>& x = P.x[walls_start + k];
      if (x[D - 1] >= 0.0) continue;
      for (std::size_t q = 0; q < footprints.size(); ++q)
        if (under(footprints[q], x)) owner[k] = static_cast<int>(q);
    }
    std::vector<std::size_t> order;
    for (std::size_t k = 0; k < n_floor; ++k)
      if (owner[k] < 0) order.push_back(walls_start + k);
    for (std::size_t q = 0; q < layout.pieces.size(); ++q) {
      StructurePiece<D>& piece = layout.pieces[q];
      const std::size_t begin = order.size();
      for (std::size_t w = walls_start + piece.wall_begin; w < walls_start + piece.wall_end; ++w) order.push_back(w);
      for (std::size_t k = 0; k < n_floor; ++k)
        if (owner[k] == static_cast<int>(q)) order.push_back(walls_start + k);
      piece.wall_begin = begin;
      piece.wall_end = order.size();
    }
    auto permute = [&](auto& a) {
      auto copy = a;
      for (std::size_t k = 0; k < order.size(); ++k) a[walls_start + k] = copy[order[k]];
    };
    permute(P.x); permute(P.v); permute(P.rho); permute(P.p); permute(P.mass);
  }
  P.n_wall = P.x.size() - P.n_material;
  P.sigma.assign(P.x.size(), Mat<D>::Zero());
  P.grad_rho.assign(P.x.size(), Vec<D>::Zero());
  P.calm.assign(P.x.size(), 0.0);
  for (std::size_t i = 0; i < P.n_material; ++i) P.sigma[i] = -P.p[i] * Mat<D>::Identity();

  // Planes. The floors are virtual particles (no-slip) or mirrors with Coulomb friction; the
  // back wall of the container is a free-slip mirror; the side walls are mirrors (free-slip
  // or Coulomb) or virtual particles; the end of the run-out region, or the crop, is open.
  // The floors also get the wall contact (our addition; it acts only past the plane): a sheet
  // one or two particles thin has pressures near zero or below, and the clamped wall pressure
  // alone let it sink into the floor (measured: the 2D flume tail at t = 6.5 s, dx = 10 mm).
  for (const auto& [at, normal] : {std::pair{point(0, 0, 0), slope_normal}, std::pair{toe, runout_normal}}) {
    DomainPlane<D> floor{at, normal};
    floor.contact = true;
    if (coulomb) floor.friction = floor_mirrors[0].friction;
    d.planes.push_back(floor);
  }
  for (const ImageGenerator<D>& g : floor_mirrors) d.images.push_back(g);
  {
    DomainPlane<D> back{point(-Lc, 0, 0), unit(1, 0, 0)};
    back.contact = true;
    d.planes.push_back(back);
    d.images.push_back(ImageGenerator<D>::mirror(back.point, back.normal, 0));
  }
  if constexpr (D == 3) {
    for (const bool upper : {false, true}) {
      DomainPlane<D> side{point(0, upper ? sw : 0.0, 0), unit(0, upper ? -1.0 : 1.0, 0)};
      // The far edge of a strip is a symmetry plane, not a wall: no contact there (nothing
      // pushes the whole flume's material off that plane), and what crosses it is reflected.
      const bool edge = upper && sw < W;
      if (edge || mirror_walls) {
        side.contact = !edge;
        if (edge) side.kind = PlaneKind::symmetry;
        ImageGenerator<D> mirror = ImageGenerator<D>::mirror(side.point, side.normal, 1);
        if (!edge && f.walls == WallKind::coulomb)
          side.friction = mirror.friction = std::tan(deg(f.wall_friction_angle));
        d.images.push_back(mirror);
      }
      d.planes.push_back(side);
    }
  }
  {
    // The end of the run-out region, or the crop (on the slope, or in the run-out region).
    DomainPlane<D> end = R >= 0.0 ? DomainPlane<D>{toe + R * unit(cs, 0, sn), unit(-cs, 0, -sn)}
                                  : DomainPlane<D>{point(plan.domain_end, 0, 0), unit(-1, 0, 0)};
    end.kind = PlaneKind::open;
    d.planes.push_back(end);
  }
  return d;
}

template <int D>
BoundaryParts boundary_parts(const Scene& s, const FlumeLayout<D>* layout, const Particles<D>& P) {
  BoundaryParts out{{"floor", "walls"}, std::vector<int>(P.n_wall, 0)};
  const auto at = [&](std::size_t w) -> const Vec<D>& { return P.x[P.n_material + w]; };
  if (!layout) {
    for (std::size_t w = 0; w < P.n_wall; ++w) out.part[w] = at(w)[D - 1] < 0.0 ? 0 : 1;
    return out;
  }
  // The side walls are virtual particles only when no-slip (build_flume's `keep`).
  const double sw = layout->plan.width;
  const bool side_walls = D == 3 && s.flume.walls == WallKind::no_slip;
  for (std::size_t w = 0; w < P.n_wall; ++w)
    if (side_walls && (at(w)[1] < 0.0 || at(w)[1] > sw)) out.part[w] = 1;
  for (std::size_t q = 0; q < layout->pieces.size(); ++q) {
    std::string name;
    for (const StructureReport& st : layout->structures)
      if (st.piece == q) name += (name.empty() ? "" : "+") + st.name;
    out.names.push_back(name.empty() ? fmt::format("piece{}", q + 1) : name);
    const StructurePiece<D>& piece = layout->pieces[q];
    for (std::size_t w = piece.wall_begin; w < piece.wall_end; ++w) out.part[w] = static_cast<int>(2 + q);
  }
  return out;
}

template BoundaryParts boundary_parts<2>(const Scene&, const FlumeLayout<2>*, const Particles<2>&);
template BoundaryParts boundary_parts<3>(const Scene&, const FlumeLayout<3>*, const Particles<3>&);
template Domain<2> build_flume<2>(const Scene&, FlumeLayout<2>&);
template Domain<3> build_flume<3>(const Scene&, FlumeLayout<3>&);

}  // namespace sph
