#pragma once
// Reports written from the database alone: reports/STUDY.md, STUDY.csv and plots/*.png.
// The same database gives the same bytes.
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace study {

// Index of the smallest x (xs ascending) beyond which y stops falling: every later step
// y_k -> y_{k+1} drops by at most tol * scale, where scale is `ref` (the value without the
// structure, the Eq. 34 companion's) when it is given and positive, else y_k. Against a fixed
// reference a metric that tends to zero, as run-out past the toe does behind tall baffles,
// stops falling once a step buys less than tol of the unobstructed value; against itself it
// would fall by a large share at every step. nullopt when y still falls at the last step (the
// sweep did not reach the critical value).
std::optional<std::size_t> critical_index(const std::vector<double>& xs, const std::vector<double>& ys, double tol,
                                          double ref = NAN);

// The same rule over replicas: y is each case's mean, [lo, hi] its replicas' range. A step
// that falls by more than tol counts as a fall only where the ranges do not overlap
// (lo_k > hi_{k+1}); where the first such step from the top lies within the spread, the
// spread swamps the trend (swamped, at step k -> k + 1) and no index is named. With one
// replica (lo = hi = y) it is critical_index.
struct CriticalHeight {
  std::optional<std::size_t> index;
  bool swamped = false;
  std::size_t step = 0;
};
CriticalHeight critical_height(const std::vector<double>& xs, const std::vector<double>& ys, const std::vector<double>& lo,
                               const std::vector<double>& hi, double tol, double ref = NAN);

// The paper's critical height (Sec. 4.2): baffles of height H are overtopped when the largest
// depth d(H) that they hold back before row 1 reaches their top, d >= H. Over heights `xs`
// (ascending) with depths `depth`: the tallest overtopped case `below` and the next, `below` + 1,
// which is not, and between them H* where d(H) = H, linear in g = d - H. `kind` says whether the
// swept heights bracket H*, or the tallest is overtopped (H* lies above it), or none is (below).
struct Overtopping {
  enum Kind { bracketed, all_overtopped, none_overtopped } kind = none_overtopped;
  std::size_t below = 0;
  double height = 0;  // H*, when bracketed
};
Overtopping overtopping(const std::vector<double>& xs, const std::vector<double>& depth);

// H*/h with its range over the replicas: [H* of the depths' minima / h_hi, H* of their maxima /
// h_lo]; the range is NaN where the minima or maxima do not bracket H*.
struct CriticalRatio {
  double ratio = NAN, lo = NAN, hi = NAN;
};
CriticalRatio critical_ratio(const std::vector<double>& xs, const Overtopping& o, const std::vector<double>& depth_lo,
                             const std::vector<double>& depth_hi, double h, double h_lo, double h_hi);

// Richardson extrapolation and the grid convergence index (Celik et al. 2008, J Fluids Eng
// 130): f1, f2, f3 on spacings h1 < h2 < h3. Fails (nullopt) when the differences vanish
// or the order cannot be found.
struct Richardson {
  double order = 0;        // observed order p
  double extrapolated = 0; // f at h -> 0
  double gci_fine = 0;     // relative error band of f1, 1.25 |(f1 - f2)/f1| / (r21^p - 1)
  bool oscillatory = false;
};
std::optional<Richardson> richardson(double h1, double f1, double h2, double f2, double h3, double f3);
// Whether the three resolutions behind r are in the asymptotic range, where Richardson's value
// and the GCI mean what they say: "" when they are, else the reason. They are not when the
// differences change sign, when p > 2.5 (the kernel's consistency order is 2 with h = k dx, so
// the differences cannot shrink faster: the coarsest level is not yet asymptotic, or errors
// cancel), or when p < 0.5 (Richardson's correction is then more than 1 / (r^0.5 - 1) times the
// last difference: 2.4 times at r = 2, 5.5 times at r = 1.4).
std::string asymptotic_range(const Richardson& r);

// A sampled series f(t) (t ascending) at `at`, linear between the samples around it; nullopt
// outside the samples or where a sample is a sentinel (|f| >= 1e299: no value then).
std::optional<double> series_at(const std::vector<double>& t, const std::vector<double>& f, double at);

// The pressure profile on a structure's upstream face at the sample of its peak force, from
// series.h5 (structures/NAME/force, structures/NAME/pressure: samples x lattice points with
// their (x, y, z) in the attribute points_xyz_m, and time): the pressure averaged across the face
// at each height z above the bed. nullopt when a dataset is missing or their sizes disagree.
struct PressureProfile {
  std::string structure;
  std::size_t sample = 0;               // index of the first sample with the largest force
  double time = 0, force = 0;           // s, N
  std::vector<double> height, pressure;  // m (ascending), Pa
  std::size_t peak() const;              // the level of the largest pressure (the lowest of equals)
};
std::optional<PressureProfile> pressure_profile(const std::string& series_file, const std::string& structure);

// The profiled structure's (below) peak as two metrics: structure.NAME.profile_peak_pressure_pa,
// the largest pressure of its profile at its peak force, and structure.NAME.profile_peak_height_m,
// that level's height above the bed (the paper's Fig. 12 reading). Empty without a profile or
// when nothing loaded the structure.
std::map<std::string, double> profile_peak_metrics(const std::string& series_file);

// The structure the report profiles: row 1's first baffle (row1.b1), else the first check dam,
// else the first structure with a pressure lattice; empty when there is none.
std::string profiled_structure(const std::string& series_file);

// `design` is a design file, a name in designs/ (find_design, with `project`), or a study name
// in the database. With `partial`, an interim report: it also shows the cases whose replica 0 is
// done but not every replica, and says so.
int cmd_report(const std::filesystem::path& db, const std::string& design, const std::filesystem::path& out_dir,
               const std::filesystem::path& project = {}, bool partial = false);

}  // namespace study
