#pragma once
// The paper's flume (Sec. 3, Fig. 4) in the flume-aligned frame: x downslope from the
// container gate, y across, z normal to the bed, gravity tilted by the slope. At x = length
// (the toe) a horizontal run-out region of the same width begins: a second floor plane at
// the slope angle above the first. The container holds the material behind the gate with a
// horizontal free surface (global frame), so the deposit is a trapezoid; the gate is gone at
// t = 0. Baffles and check dams are boxes of fixed virtual particles standing normal to the
// bed.
//
// "Model only what a scene needs": plan_model() picks plane strain for scenes uniform across
// the width, the narrowest mirror strip that reproduces a mirror-symmetric baffle layout, or
// the full width. Extensive results are scaled back to the whole flume. A scene that does not
// measure its run-out (run.measure_runout = false) is cropped past its last structure or probe.
#include <string>
#include <vector>

#include "geometry/tank.hpp"
#include "probes/probes.hpp"

namespace sph {

enum class ModelKind { plane_strain, strip, full };

struct ModelPlan {
  ModelKind kind = ModelKind::full;
  int strips = 1;               // the strip is 1/strips of the width (strip model)
  double width = 0.0;           // simulated width in y, m (0 in plane strain)
  double width_fraction = 1.0;  // simulated share of the width (plane strain: 1, a slice
                                // that stands for all of it)
  std::string reason;           // one line, for `sph check` and the log
  std::string name() const;     // "2d", "strip" or "full" (summary model.kind)
  // Along the flume: the simulated domain ends `domain_end` m from the gate, in an open plane
  // that removes what passes it. Uncropped, that is the end of the run-out region.
  double domain_end = 0.0;
  bool cropped = false;
  std::string crop_reason;      // one line, for `sph check` and the log: the domain and why
};

// How far past the last thing a cropped flume measures its domain reaches: run.crop_margin
// (0.5 m by default), and never less than 8h, four kernel supports. The open end is a new
// front: the material before it drains off faster than a continuing flow lets it, and the
// slow tail of a flow feels that far upstream. Measured on the 2D flume at dx = 10 mm, to
// 4.8 s (README, "Speed against error"): a flow plane 0.14 m (8h) before the crop passed
// 3.8% more volume than without it, 0.3 m before it 2.4%, 0.5 m 1.3%; in the main flow
// (to 2.5 s) 8h gave 0.2-1.8%.
double crop_margin(const Scene& s);

// Throws InputError when the scene asks for a model it cannot have.
ModelPlan plan_model(const Scene& s);

// A simulated structure: a contiguous range of virtual particles and the pressure lattice on
// its upstream face.
template <int D>
struct StructurePiece {
  std::size_t wall_begin = 0, wall_end = 0;  // offsets into the walls, [n_material + .., )
  std::vector<Vec<D>> lattice;               // pressure points on the upstream face
  std::vector<double> point_area;            // face area each point stands for (m2; m in 2D)
  // The paper's measure (Sec. 4.3): 10 points up the middle of the face, each standing for
  // the piece's whole width over a tenth of the height (in 2D the lattice's own points).
  std::vector<Vec<D>> centre_line;
  std::vector<double> centre_area;
};

// A structure of the whole flume as the summary reports it, and the piece that stands for it:
// its force is `scale` times the piece's (mirror copies and cut halves included).
struct StructureReport {
  std::string name;  // row1.b2, dam1
  std::size_t piece = 0;
  double scale = 1.0;
};

struct RowReport {
  std::string name;                     // row1
  std::vector<std::size_t> structures;  // indices into FlumeLayout::structures
};

template <int D>
struct FlumeLayout {
  ModelPlan plan;
  double slope = 0.0;   // rad
  double toe = 0.0;     // x of the toe
  double extensive_scale = 1.0;  // whole flume / simulated, for mass, energy and volume
  std::vector<StructurePiece<D>> pieces;
  std::vector<StructureReport> structures;
  std::vector<RowReport> rows;

  // Distance along the flume from the gate: x on the slope; past the bisector of the kink,
  // the toe plus the distance along the run-out floor.
  double distance(const Vec<D>& p) const {
    const double c = std::cos(slope), s = std::sin(slope);
    const double dx = p[0] - toe, dz = p[D - 1];
    // The bisector of the kink has the direction (t1 + t2) / |t1 + t2|, t2 = (cos, sin).
    if (dx * (1.0 + c) + dz * s <= 0.0) return p[0];
    return toe + dx * c + dz * s;
  }
  // A gauge at `at` from the gate: on the slope, or on the run-out floor past the toe.
  GaugeLine<D> gauge_line(double at) const {
    auto v = [](double x, double z) { Vec<D> r = Vec<D>::Zero(); r[0] = x; r[D - 1] = z; return r; };
    if (at <= toe) return {v(at, 0.0), v(1.0, 0.0), v(0.0, 1.0)};
    const double c = std::cos(slope), s = std::sin(slope);
    return {v(toe + (at - toe) * c, (at - toe) * s), v(c, s), v(-s, c)};
  }
};

template <int D>
Domain<D> build_flume(const Scene& s, FlumeLayout<D>& layout);

// The boundary's parts, for output: each virtual particle's index into `names`. 0 "floor": the
// virtual particles below the bed; 1 "walls": the no-slip side walls (3D, outside the
// simulated width); 2 + q: structure piece q with the floor under it, named by the structures
// of the whole flume it stands for ("row1.b2", or "row1.b1+row1.b3" for a strip's piece that
// stands for a baffle and its mirror copy). A tank (no layout): "floor" below z = 0, "walls"
// else. `P` is the scene as built, before it is distributed.
struct BoundaryParts {
  std::vector<std::string> names;
  std::vector<int> part;  // per virtual particle, in the order of P's walls
};
template <int D>
BoundaryParts boundary_parts(const Scene& s, const FlumeLayout<D>* layout, const Particles<D>& P);

}  // namespace sph
