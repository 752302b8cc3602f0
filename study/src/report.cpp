#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numeric>
#include <numbers>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "design.hpp"
#include "error.hpp"
#include "keys.hpp"
#include "pictures.hpp"
#include "rules.hpp"
#include "series.hpp"
#include "store.hpp"

namespace study {

CriticalHeight critical_height(const std::vector<double>& xs, const std::vector<double>& ys, const std::vector<double>& lo,
                               const std::vector<double>& hi, double tol, double ref) {
  CriticalHeight out;
  const std::size_t n = xs.size();
  if (ys.size() != n || lo.size() != n || hi.size() != n || n < 2) return out;
  std::optional<std::size_t> found;
  for (std::size_t k = n - 1; k-- > 0;) {
    const double drop = ys[k] - ys[k + 1], scale = ref > 0 ? ref : ys[k];
    if (!(scale > 0 && drop > tol * scale)) {
      found = k;
      continue;
    }
    if (!(lo[k] > hi[k + 1])) {  // a fall, but the two ranges overlap: not a change
      out.swamped = true;
      out.step = k;
      return out;
    }
    break;
  }
  out.index = found;
  return out;
}

std::optional<std::size_t> critical_index(const std::vector<double>& xs, const std::vector<double>& ys, double tol,
                                          double ref) {
  return critical_height(xs, ys, ys, ys, tol, ref).index;
}

Overtopping overtopping(const std::vector<double>& xs, const std::vector<double>& depth) {
  Overtopping out;
  const std::size_t n = std::min(xs.size(), depth.size());
  std::size_t k = n;
  while (k-- > 0 && !(depth[k] >= xs[k])) {}  // the tallest overtopped case (a missing depth is not)
  if (k >= n) return out;                      // none
  if (k + 1 == n) {
    out.kind = Overtopping::all_overtopped;
    out.below = k;
    return out;
  }
  const double ga = depth[k] - xs[k], gb = depth[k + 1] - xs[k + 1];  // ga >= 0 > gb
  out.kind = Overtopping::bracketed;
  out.below = k;
  out.height = xs[k] + (xs[k + 1] - xs[k]) * ga / (ga - gb);
  return out;
}

CriticalRatio critical_ratio(const std::vector<double>& xs, const Overtopping& o, const std::vector<double>& depth_lo,
                             const std::vector<double>& depth_hi, double h, double h_lo, double h_hi) {
  CriticalRatio r;
  if (o.kind != Overtopping::bracketed) return r;
  r.ratio = o.height / h;
  const Overtopping lo = overtopping(xs, depth_lo), hi = overtopping(xs, depth_hi);
  if (lo.kind == Overtopping::bracketed && hi.kind == Overtopping::bracketed) {
    r.lo = lo.height / h_hi;
    r.hi = hi.height / h_lo;
  }
  return r;
}

std::optional<Richardson> richardson(double h1, double f1, double h2, double f2, double h3, double f3) {
  const double r21 = h2 / h1, r32 = h3 / h2;
  const double e21 = f2 - f1, e32 = f3 - f2;
  if (!(r21 > 1 && r32 > 1) || e21 == 0 || e32 == 0) return std::nullopt;
  const double s = e32 / e21 > 0 ? 1.0 : -1.0;
  double p = std::abs(std::log(std::abs(e32 / e21))) / std::log(r21);
  for (int it = 0; it < 100; ++it) {  // fixed point of Celik's Eq. for unequal ratios
    const double q = std::log((std::pow(r21, p) - s) / (std::pow(r32, p) - s));
    const double next = std::abs(std::log(std::abs(e32 / e21)) + q) / std::log(r21);
    if (!std::isfinite(next)) return std::nullopt;
    if (std::abs(next - p) < 1e-12) {
      p = next;
      break;
    }
    p = next;
  }
  if (!(p > 1e-6) || !std::isfinite(p)) return std::nullopt;
  Richardson r;
  r.order = p;
  const double rp = std::pow(r21, p);
  r.extrapolated = (rp * f1 - f2) / (rp - 1);
  r.gci_fine = f1 != 0 ? 1.25 * std::abs((f1 - f2) / f1) / (rp - 1) : NAN;
  r.oscillatory = s < 0;
  return r;
}

std::string asymptotic_range(const Richardson& r) {
  if (r.oscillatory) return "no: oscillating";
  if (r.order > 2.5) return "no: p > 2.5";
  if (r.order < 0.5) return "no: p < 0.5";
  return "yes";
}

std::optional<double> series_at(const std::vector<double>& t, const std::vector<double>& f, double at) {
  if (t.size() != f.size()) return std::nullopt;
  const auto k = std::upper_bound(t.begin(), t.end(), at) - t.begin();
  if (k == 0 || k == static_cast<std::ptrdiff_t>(t.size())) return std::nullopt;
  const double t0 = t[k - 1], t1 = t[k], f0 = f[k - 1], f1 = f[k];
  if (!(std::abs(f0) < 1e299 && std::abs(f1) < 1e299) || !(t1 > t0)) return std::nullopt;
  return f0 + (f1 - f0) * (at - t0) / (t1 - t0);
}

std::optional<PressureProfile> pressure_profile(const std::string& file, const std::string& structure) {
  const std::string base = "structures/" + structure;
  const auto t = read_series(file, "time");
  const auto f = read_series(file, base + "/force");
  const auto p = read_matrix(file, base + "/pressure");
  const auto xyz = read_attribute(file, base + "/pressure", "points_xyz_m");
  if (!t || !f || !p || !xyz || f->empty() || p->rows != f->size() || t->size() != f->size() || p->cols == 0 ||
      xyz->size() != 3 * p->cols)
    return std::nullopt;
  PressureProfile out;
  out.structure = structure;
  out.sample = static_cast<std::size_t>(std::max_element(f->begin(), f->end()) - f->begin());
  out.time = (*t)[out.sample];
  out.force = (*f)[out.sample];
  // Heights of the lattice rows; the points of one row share z up to rounding.
  std::vector<double> zs;
  for (std::size_t c = 0; c < p->cols; ++c) zs.push_back((*xyz)[3 * c + 2]);
  std::vector<double> levels = zs;
  std::sort(levels.begin(), levels.end());
  const double tol = 1e-9 * std::max(1.0, std::abs(levels.back()));
  levels.erase(std::unique(levels.begin(), levels.end(), [&](double a, double b) { return b - a <= tol; }), levels.end());
  // Each level's mean across the face, weighted by the face area of each point where the
  // file has it (a point on a mirror stands for half a cell).
  const auto area = read_attribute(file, base + "/pressure", "point_area_m2");
  const bool weighted = area && area->size() == p->cols;
  std::vector<double> sum(levels.size(), 0.0), n(levels.size(), 0.0);
  for (std::size_t c = 0; c < p->cols; ++c) {
    const auto k = static_cast<std::size_t>(std::lower_bound(levels.begin(), levels.end(), zs[c] - tol) - levels.begin());
    const double w = weighted ? (*area)[c] : 1.0;
    sum[k] += w * p->at(out.sample, c);
    n[k] += w;
  }
  for (std::size_t k = 0; k < levels.size(); ++k) {
    out.height.push_back(levels[k]);
    out.pressure.push_back(sum[k] / n[k]);
  }
  return out;
}

std::size_t PressureProfile::peak() const {
  return static_cast<std::size_t>(std::max_element(pressure.begin(), pressure.end()) - pressure.begin());
}

std::map<std::string, double> profile_peak_metrics(const std::string& file) {
  const std::string structure = profiled_structure(file);
  if (structure.empty()) return {};
  const auto prof = pressure_profile(file, structure);
  if (!prof || prof->pressure.empty() || !(prof->force > 0)) return {};
  const std::size_t top = prof->peak();
  const std::string at = "structure." + structure;
  return {{at + ".profile_peak_pressure_pa", prof->pressure[top]}, {at + ".profile_peak_height_m", prof->height[top]}};
}

std::string profiled_structure(const std::string& file) {
  std::vector<std::string> with_lattice;
  for (const auto& n : list_group(file, "structures")) {
    const auto members = list_group(file, "structures/" + n);
    if (std::find(members.begin(), members.end(), "pressure") != members.end()) with_lattice.push_back(n);
  }
  const auto has = [&](const std::string& n) { return std::find(with_lattice.begin(), with_lattice.end(), n) != with_lattice.end(); };
  for (const char* preferred : {"row1.b1", "dam1"})
    if (has(preferred)) return preferred;
  for (const char* prefix : {"row1.", "dam"})
    for (const auto& n : with_lattice)
      if (n.starts_with(prefix)) return n;
  return with_lattice.empty() ? "" : with_lattice.front();
}

namespace {

struct CaseData {
  std::string id, role, status, end_reason, series;
  int exit_code = 0;
  double wall = NAN;
  std::map<std::string, std::string> params;  // axis key -> text
  std::map<std::string, double> values;       // axis key -> number, when numeric
  std::map<std::string, double> m;            // numeric metrics
  std::map<std::string, std::string> text;    // text metrics
  toml::table scene;
  std::optional<double> width;
  std::vector<std::vector<double>> eq34;      // alpha, rho, v, h, w, beta, F, peak, ratio
  std::string group, companion_id, companion_gauge;
  // Over the replicas: m holds each metric's mean over the done replicas, lo and hi its range.
  std::map<std::string, double> lo, hi;
  std::map<std::string, double> own;  // replica 0's metrics: the run whose files (series, particles) the report reads
  int replicas = 1, replicas_done = 0;
  // In the report's tables and plots: every replica done, or (an interim report, --partial)
  // replica 0 done, whose files the report reads.
  bool shown = false;
  double metric(const std::string& k) const {
    const auto it = m.find(k);
    return it == m.end() ? NAN : it->second;
  }
  double low(const std::string& k) const {
    const auto it = lo.find(k);
    return it == lo.end() ? metric(k) : it->second;
  }
  double high(const std::string& k) const {
    const auto it = hi.find(k);
    return it == hi.end() ? metric(k) : it->second;
  }
  // "18.3 (17.1–19.4)": the mean and the range where replicas differ; the value alone otherwise.
  std::string cell(const std::string& k) const;
};

std::string num(double v) {
  if (!std::isfinite(v)) return "–";
  return fmt::format("{:.4g}", v);
}

void write_text(const std::filesystem::path& p, const std::string& s) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary);
  out << s;
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

std::string row_of(const std::string& structure) { return structure.substr(0, structure.find('.')); }

// Peak force per row: max over structure.ROW[.x].peak_force_n.
std::map<std::string, double> row_forces(const CaseData& c) {
  std::map<std::string, double> out;
  for (const auto& [k, v] : c.m)
    if (k.starts_with("structure.") && k.ends_with(".peak_force_n")) {
      const std::string name = k.substr(10, k.size() - 10 - 13);
      auto& f = out[row_of(name)];
      f = std::max(f, v);
    }
  return out;
}

// "36 s", "8.1 min", "15.4 h", "2.3 d"
std::string duration(double s) {
  if (!std::isfinite(s)) return "–";
  if (s < 60) return fmt::format("{:.0f} s", s);
  if (s < 3600) return fmt::format("{:.2g} min", s / 60);
  if (s < 86400) return fmt::format("{:.3g} h", s / 3600);
  return fmt::format("{:.3g} d", s / 86400);
}

std::string CaseData::cell(const std::string& k) const {
  const double v = metric(k), a = low(k), b = high(k);
  if (replicas_done < 2 || !std::isfinite(v) || a == b) return num(v);
  return fmt::format("{} ({}–{})", num(v), num(a), num(b));
}

// The largest load on one structure (a baffle or a dam; not a row's total), which Eq. 34 with
// w = one structure's width predicts: per replica in aggregate(), its mean over them here.
const char* max_force_key = "report.max_force_n";
double max_force(const CaseData& c) { return c.metric(max_force_key); }
std::string row_force_key(const std::string& row) { return "report." + row + ".peak_force_n"; }
// E_D/E_P(0): the fraction of the release's potential energy dissipated by the end.
const char* energy_ratio_key = "report.dissipated_fraction";

// The replicas of one case (replica 0 first) as one: replica 0's identity, scene, series and
// Eq. 34 rows, each metric's mean over the done replicas with its range (the largest load on
// one structure and each row's load taken per replica first), and the mean wall time. Done
// when every replica is; a case none of whose replicas is done keeps replica 0's metrics.
// Shown when done, or with `partial` when replica 0 is.
CaseData aggregate(const std::vector<CaseData>& reps, bool partial) {
  std::vector<CaseData> rs = reps;
  for (CaseData& r : rs) {
    if (const auto f = single_structure_peak_force(r.m)) r.m[max_force_key] = *f;
    for (const auto& [row, f] : row_forces(r)) r.m[row_force_key(row)] = f;
    if (r.m.count("energy.dissipated_final_j") && r.metric("energy.potential_initial_j") > 0)
      r.m[energy_ratio_key] = r.metric("energy.dissipated_final_j") / r.metric("energy.potential_initial_j");
  }
  CaseData c = rs.front();
  c.own = c.m;
  c.replicas = static_cast<int>(rs.size());
  c.replicas_done = static_cast<int>(std::count_if(rs.begin(), rs.end(), [](const CaseData& r) { return r.status == "done"; }));
  c.shown = c.replicas_done == c.replicas || (partial && rs.front().status == "done");
  if (c.replicas_done == 0) return c;
  std::map<std::string, std::vector<double>> values;
  double wall = 0;
  for (const CaseData& r : rs)
    if (r.status == "done") {
      for (const auto& [k, v] : r.m) values[k].push_back(v);
      wall += r.wall;
    }
  c.m.clear();
  for (const auto& [k, v] : values) {
    double sum = 0;
    for (const double x : v) sum += x;
    c.m[k] = sum / static_cast<double>(v.size());
    c.lo[k] = *std::min_element(v.begin(), v.end());
    c.hi[k] = *std::max_element(v.begin(), v.end());
  }
  c.wall = wall / c.replicas_done;
  if (c.replicas_done == c.replicas) c.status = "done";
  else c.status = fmt::format("{} of {} replicas done", c.replicas_done, c.replicas);
  return c;
}

std::string table_md(const std::vector<std::string>& head, const std::vector<std::vector<std::string>>& rows) {
  std::string out = "|";
  for (const auto& h : head) out += " " + h + " |";
  out += "\n|";
  for (std::size_t i = 0; i < head.size(); ++i) out += "---|";
  out += "\n";
  for (const auto& r : rows) {
    out += "|";
    for (const auto& c : r) out += " " + c + " |";
    out += "\n";
  }
  return out;
}

bool run_gnuplot(const std::filesystem::path& dir, const std::string& script_name) {
  const std::string cmd = fmt::format("cd '{}' && gnuplot '{}' 2> '{}.err'", dir.string(), script_name, script_name);
  const bool ok = std::system(cmd.c_str()) == 0;
  if (ok) std::filesystem::remove(dir / (script_name + ".err"));
  return ok;
}

// Every line plot: the terminal, a grid, and the legend outside the axes, right of them in a box
// (it covers neither the data nor the axes' labels).
const char* png_terminal = "set terminal png size 900,500 font ',10' noenhanced\nset grid\nset key outside right top vertical box samplen 2\n";

// Text inside a single-quoted gnuplot string ('' is a quote).
std::string gnuplot_quoted(const std::string& s) {
  std::string out;
  for (const char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out;
}

// An axis of the design with its unit, from the scene schema ("baffles.height (m)"); a rule's
// spacing is in m.
std::string axis_label(const std::string& key) {
  const std::string unit = key.starts_with("rules.") ? "m" : sph::key_unit(key);
  return unit.empty() ? key : fmt::format("{} ({})", key, unit);
}

// Metrics compared across resolutions: physical results, not bookkeeping.
bool is_result(const std::string& k) {
  for (const char* p : {"runout_m", "front_position_m", "front_at_", "time_to_rest_s", "energy.", "gauge.", "structure.", "flow_plane."})
    if (k.starts_with(p)) return true;
  return false;
}


// A study as its report reads it: the design, every case with its latest run and metrics, and
// the choices several sections share.
struct StudyData {
  std::string name, scene_path;
  Design design;
  std::vector<std::string> axes;
  std::vector<CaseData> cases;
  std::vector<const CaseData*> main_cases, companions;  // into `cases`
  std::set<std::string> planes;                         // flow planes with a peak rate in some case
  // The trend metric: run-out past the toe, or the front's final distance from the gate when no
  // case has material in the run-out region (a tank scene, or a flow that stops on the slope).
  bool runout_reached = false;
  std::string ykey, ylabel;
  bool partial = false;  // an interim report: cases with replica 0 done are shown (--partial)
};

// The plot files of a report and the images they give, in the order the report lists them.
struct Plots {
  std::filesystem::path dir;
  std::vector<std::string> images;  // "alt](plots/file.png)": a Markdown image without its "!["
};

// "a = 1, b = 2" (or "a=1 b=2" when compact) over the axes other than `except`.
std::string label(const CaseData& c, const std::vector<std::string>& axes, const std::string& except, bool compact) {
  std::string g;
  for (const auto& a : axes)
    if (a != except)
      g += fmt::format("{}{}{}{}", g.empty() ? "" : compact ? " " : ", ", a, compact ? "=" : " = ",
                       c.params.count(a) ? c.params.at(a) : "");
  return g;
}

// The keys that choose how a scene is solved, not what it is: the numerics.* keys and h / Δx.
bool is_numerics_axis(const std::string& a) { return a.starts_with("numerics.") || a == "resolution.h_factor"; }

// The design's axes other than the numerics: cases equal on these solve the same scene.
std::vector<std::string> scene_axes(const std::vector<std::string>& axes) {
  std::vector<std::string> out;
  for (const auto& a : axes)
    if (!is_numerics_axis(a)) out.push_back(a);
  return out;
}

// The finished main cases with a number on `axis`, grouped by their other parameters (the
// label above), each group in ascending `axis`.
std::map<std::string, std::vector<const CaseData*>> groups_along(const StudyData& s, const std::string& axis, bool compact) {
  std::map<std::string, std::vector<const CaseData*>> groups;
  for (const auto* c : s.main_cases)
    if (c->shown && c->values.count(axis)) groups[label(*c, s.axes, axis, compact)].push_back(c);
  for (auto& [g, list] : groups)
    std::sort(list.begin(), list.end(), [&](auto* a, auto* b) { return a->values.at(axis) < b->values.at(axis); });
  return groups;
}

CaseData load_case(Store& store, const std::vector<Cell>& row, const std::vector<std::string>& axes) {
  CaseData c;
  c.id = row[0].s;
  c.role = row[1].s;
  c.scene = toml::parse(row[2].s);
  c.width = row[3].number();
  c.status = row[6].kind == Cell::null ? "pending" : row[6].s;
  c.exit_code = static_cast<int>(row[7].i);
  c.end_reason = row[8].s;
  c.wall = row[9].number().value_or(NAN);
  c.series = row[10].s;
  c.group = row[11].kind == Cell::null ? c.id : row[11].s;
  c.companion_id = row[12].s;
  c.companion_gauge = row[13].s;
  for (const auto& key : axes) {
    const Table v = store.query(fmt::format("SELECT \"{}\" FROM cases WHERE id = ?1", column_name(key)), {c.id});
    if (!v.rows.empty() && v.rows[0][0].kind != Cell::null) {
      c.params[key] = v.rows[0][0].kind == Cell::real ? num(v.rows[0][0].d) : v.rows[0][0].str();
      if (const auto x = v.rows[0][0].number()) c.values[key] = *x;
    }
  }
  if (row[5].kind != Cell::null) {
    for (const auto& mr : store.query("SELECT key, value, text FROM metrics WHERE run_id = ?1 ORDER BY key", {row[5].str()}).rows) {
      if (mr[1].kind != Cell::null) c.m[mr[0].s] = *mr[1].number();
      else c.text[mr[0].s] = mr[2].s;
    }
  }
  // A case continued from checkpoints has one run per launch; its cost is the engine's own
  // wall time, summed over every launch (summary.toml's wall_time_s), not the last launch's.
  if (const auto it = c.m.find("wall_time_s"); it != c.m.end() && it->second > 0) c.wall = it->second;
  for (const auto& er : store.query("SELECT alpha, density_kgpm3, velocity_mps, depth_m, width_m, beta_deg, force_n, "
                                    "peak_force_n, ratio FROM eq34 WHERE case_id = ?1 ORDER BY alpha", {c.id}).rows) {
    std::vector<double> v;
    for (const auto& cell : er) v.push_back(cell.number().value_or(NAN));
    c.eq34.push_back(v);
  }
  return c;
}

// The peak of the pressure profile on row 1 (or the first dam) and its height, from each run's
// series, as metrics that the convergence table carries like the summary's.
void add_profile_peaks(std::map<std::string, std::vector<CaseData>>& replicas) {
  for (auto& [g, rs] : replicas)
    for (auto& c : rs)
      if (c.status == "done" && !c.series.empty() && std::filesystem::exists(c.series))
        for (const auto& [k, v] : profile_peak_metrics(c.series)) c.m[k] = v;
}

// The front at fixed times, from each run's series: at a quarter, half and three quarters of
// the shortest simulated time of the study's finished runs (rounded to 10 ms), as the metrics
// front_at_<t>s_m, linear between samples. A run whose front left the domain (a cropped flume)
// has none after that.
void add_front_at_fixed_times(std::map<std::string, std::vector<CaseData>>& replicas) {
  double end = INFINITY;
  for (const auto& [g, rs] : replicas)
    for (const auto& c : rs)
      if (c.status == "done" && std::isfinite(c.metric("sim_time_s"))) end = std::min(end, c.metric("sim_time_s"));
  if (!std::isfinite(end) || end <= 0) return;
  for (auto& [g, rs] : replicas)
    for (auto& c : rs) {
      if (c.status != "done" || c.series.empty() || !std::filesystem::exists(c.series)) continue;
      const auto t = read_series(c.series, "time"), f = read_series(c.series, "front_position");
      if (!t || !f || t->size() != f->size() || t->size() < 2) continue;
      for (int q = 1; q <= 3; ++q) {
        const double at = std::round(end * q / 4 * 100) / 100;
        if (const auto v = series_at(*t, *f, at)) c.m[fmt::format("front_at_{}s_m", num(at))] = *v;
      }
    }
}

// The study `name` from the database: its design as recorded, and every case with its latest run.
void load_study(Store& store, const std::filesystem::path& db, const std::string& name, const std::string& design_arg,
                StudyData& s) {
  const Table st = store.query("SELECT description, design_path, design_text, scene_path FROM studies WHERE name = ?1", {name});
  if (st.rows.empty()) fail("study report", "design", design_arg, fmt::format("a study recorded in {}", db.string()));
  s.name = name;
  s.scene_path = st.rows[0][3].s;
  s.design = parse_design(st.rows[0][2].s, st.rows[0][1].s, std::filesystem::path(st.rows[0][1].s).parent_path());
  s.axes = s.design.axis_keys();
  store.refresh_view(name);
  const Table base = store.query(
      "SELECT sc.case_id, sc.role, c.scene_text, c.structure_width_m, c.params_json, r.id, r.status, r.exit_code, "
      "r.end_reason, r.wall_time_s, s.path, c.case_group, c.companion_id, c.companion_gauge "
      "FROM study_cases sc JOIN cases c ON c.id = sc.case_id "
      "LEFT JOIN runs r ON r.id = (SELECT MAX(id) FROM runs WHERE case_id = sc.case_id) "
      "LEFT JOIN series s ON s.run_id = r.id WHERE sc.study = ?1 ORDER BY sc.ord",
      {name});
  std::vector<std::string> order;  // groups in the order of their replica 0
  std::map<std::string, std::vector<CaseData>> replicas;
  for (const auto& row : base.rows) {
    CaseData c = load_case(store, row, s.axes);
    c.series = store.file_of(c.series);
    if (!replicas.count(c.group)) order.push_back(c.group);
    replicas[c.group].push_back(std::move(c));
  }
  add_front_at_fixed_times(replicas);
  add_profile_peaks(replicas);
  for (const auto& g : order) s.cases.push_back(aggregate(replicas.at(g), s.partial));
  for (const auto& c : s.cases) (c.role == "case" ? s.main_cases : s.companions).push_back(&c);
  for (const auto& c : s.cases)
    for (const auto& [k, v] : c.m)
      if (k.starts_with("flow_plane.") && k.ends_with(".peak_m3ps")) s.planes.insert(k.substr(11, k.size() - 11 - 10));
  s.runout_reached = std::any_of(s.main_cases.begin(), s.main_cases.end(), [](auto* c) { return c->metric("runout_m") > 0; });
  s.ykey = s.runout_reached ? "runout_m" : "front_position_m";
  s.ylabel = s.runout_reached ? "run-out" : "front position";
}

// A design or scene path as a reader of any checkout finds it: from its `designs` folder on
// ("designs/scenes/flume.toml"), else the file name; never the machine's absolute path.
std::string shown_path(const std::filesystem::path& p) {
  std::filesystem::path out;
  bool in = false;
  for (const auto& part : p) {
    in = in || part == "designs";
    if (in) out /= part;
  }
  return in ? out.generic_string() : p.filename().string();
}

// The title, the description, the counts and the design's axes, sets and rules.
std::string section_header(const StudyData& s, const std::filesystem::path& db) {
  const Design& d = s.design;
  const auto count = [&](const char* status) {
    return std::count_if(s.cases.begin(), s.cases.end(), [&](const CaseData& c) { return c.status == status; });
  };
  std::string md = fmt::format("# Study {}\n\n", s.name);
  if (!d.description.empty()) md += d.description + "\n\n";
  const auto part = std::count_if(s.cases.begin(), s.cases.end(), [](const CaseData& c) { return c.replicas_done > 0 && c.status != "done"; });
  const auto running = count("running");
  md += fmt::format("Design `{}`, {} `{}`. {} cases and {} Eq. 34 companions: {} done, {}{}{} failed, {} pending. "
                    "Written by `study report` from `{}` alone.\n\n",
                    shown_path(d.source), d.scene_paths.size() > 1 ? "scenes" : "scene", shown_path(s.scene_path),
                    s.main_cases.size(), s.companions.size(), count("done"),
                    part ? fmt::format("{} with some of their replicas done, ", part) : "",
                    running ? fmt::format("{} running, ", running) : "", count("failed"),
                    s.cases.size() - count("done") - count("failed") - part - running, db.filename().string());
  for (const auto& a : d.sweep) md += fmt::format("- sweep `{}` = {}\n", a.key, format_value(a.values));
  for (const auto& a : d.zip) md += fmt::format("- zip `{}` = {}\n", a.key, format_value(a.values));
  for (auto&& [k, v] : d.set) md += fmt::format("- set `{}` = {}\n", k.str(), format_value(v));
  for (auto&& [k, v] : d.rules) md += fmt::format("- rule `{}` = {}\n", k.str(), format_value(v));
  const auto interim = std::count_if(s.cases.begin(), s.cases.end(), [](const CaseData& c) { return c.shown && c.status != "done"; });
  if (s.partial)
    md += fmt::format("\n**Interim report** (`--partial`): a case is shown once its replica 0 is done. {} of those shown "
                      "{} not all {} replicas done: such a case reads the mean and range over the replicas done (its "
                      "status says how many), so its range understates the spread, and with replica 0 alone it has none.\n",
                      interim, interim == 1 ? "has" : "have", s.design.replicas);
  return md + "\n";
}

// One row per case: its parameters, status, cost and results; then the failures.
std::string section_cases(const StudyData& s) {
  std::set<std::string> rows_seen;
  bool any_runout = false, any_eq34 = false;
  for (const auto& c : s.cases) {
    for (const auto& [r, f] : row_forces(c)) rows_seen.insert(r);
    any_runout = any_runout || c.m.count("runout_m");
    any_eq34 = any_eq34 || !c.eq34.empty();
  }
  std::vector<std::string> head{"case", "role"};
  for (const auto& a : s.axes) head.push_back("`" + a + "`");
  for (const char* h : {"status", "model", "particles", "steps", "particle-steps", "wall (s)"}) head.push_back(h);
  if (any_runout) head.push_back("run-out (m)");
  head.push_back("front (m)");
  for (const auto& r : rows_seen) head.push_back(fmt::format("peak F {} (N)", r));
  if (any_eq34) {
    head.push_back("Eq. 34 F (N)");
    head.push_back("peak / Eq. 34");
    head.push_back("α = F / (ρ v² sin β h w)");
  }
  for (const char* h : {"E_P0 (J)", "E_K peak (J)", "E_D end (J)", "time to rest (s)"}) head.push_back(h);
  for (const auto& p : s.planes) head.push_back(fmt::format("peak Q {} (m3/s)", p));
  std::vector<std::vector<std::string>> rows;
  for (const auto& c : s.cases) {
    std::vector<std::string> r{"`" + c.id + "`", c.role};
    for (const auto& a : s.axes) r.push_back(c.params.count(a) ? c.params.at(a) : "");
    r.push_back(c.status == "failed" ? fmt::format("failed ({}, exit {})", c.end_reason, c.exit_code) : c.status);
    r.push_back(c.text.count("model.kind") ? fmt::format("{} ({:.3g} of width)", c.text.at("model.kind"), c.metric("model.width_fraction")) : "–");
    r.push_back(num(c.metric("particles")));
    r.push_back(num(c.metric("steps")));
    r.push_back(num(c.metric("particles") * c.metric("steps")));
    r.push_back(num(c.wall));
    if (any_runout) r.push_back(c.cell("runout_m"));
    r.push_back(c.cell("front_position_m"));
    for (const auto& row : rows_seen) r.push_back(c.cell(row_force_key(row)));
    if (any_eq34) {
      // "a–b", or "–" where either end is missing (the ratio of a case not yet done)
      const auto band = [](double a, double b) { return std::isfinite(a) && std::isfinite(b) ? fmt::format("{}–{}", num(a), num(b)) : "–"; };
      r.push_back(c.eq34.size() >= 2 ? band(c.eq34.front()[6], c.eq34.back()[6]) : "–");
      r.push_back(c.eq34.size() >= 2 ? band(c.eq34.back()[8], c.eq34.front()[8]) : "–");
      // Eq. 34 read backwards: the alpha this structure's peak load implies (ratio x alpha).
      r.push_back(c.eq34.empty() ? "–" : num(c.eq34.front()[8] * c.eq34.front()[0]));
    }
    for (const char* k : {"energy.potential_initial_j", "energy.kinetic_peak_j", "energy.dissipated_final_j", "time_to_rest_s"})
      r.push_back(c.cell(k));
    for (const auto& p : s.planes) r.push_back(c.cell("flow_plane." + p + ".peak_m3ps"));
    rows.push_back(std::move(r));
  }
  std::string md = "## Cases\n\nSpeed against error: each row gives the model the run used, its particle-steps and its wall "
                   "time next to its results. Peak F of a row is the row's total (all its baffles, whole flume width); Eq. 34, "
                   "its ratio and the α the peak implies (Eq. 34 read backwards, v and h from the companion's gauge) are for "
                   "one structure (w = one baffle's width, or the flume's for a dam)." +
                   (s.design.replicas > 1 ? fmt::format(" Each case ran as {} replicas (the lattice jittered by {} Δx, seed = "
                                                        "the replica, replica 0 unperturbed): a result reads mean (min–max) over "
                                                        "the done replicas; particles, steps and wall time are means.",
                                                        s.design.replicas, num(s.design.replica_jitter))
                                          : std::string()) +
                   "\n\n" +
                   table_md(head, rows) + "\n";
  for (const auto& c : s.cases)
    if (c.status == "failed") md += fmt::format("- `{}` failed: {} (exit {})\n", c.id, c.end_reason, c.exit_code);
  return md;
}

// Where a check-dam spacing rule put the dams of each case (Eq. 35).
std::string section_check_dams(const StudyData& s) {
  if (!s.design.rules.get("check_dam_spacing")) return "";
  std::vector<std::vector<std::string>> pr;
  for (const auto* c : s.main_cases) {
    std::string pos;
    if (const toml::array* dams = c->scene.get("check_dams") ? c->scene.get("check_dams")->as_array() : nullptr)
      for (const auto& dam : *dams) pos += (pos.empty() ? "" : ", ") + num(as_number(dam.as_table()->get("distance")).value_or(NAN));
    pr.push_back({"`" + c->id + "`", label(*c, s.axes, "", false), pos});
  }
  return "\n## Check-dam positions\n\n" + table_md({"case", "parameters", "dam distances (m)"}, pr) +
         "\nVan Dine (Eq. 35): L = H / ((1 − n) tan θ). The paper prints 0.66 m for H = 0.12 m, n = 3/4, θ = 26°; "
         "the formula gives 0.984 m (0.656 m comes out with H = 0.08 m, the dam's thickness).\n";
}

// The upstream gauge of a baffle scene: the last gauge before row 1's upstream face; empty
// when there is none (or no baffles).
std::string upstream_gauge(const toml::table& scene) {
  const auto rows_of = [&](const char* key) {
    const toml::node* n = scene.get(key);
    return n && n->as_array() ? n->as_array() : nullptr;
  };
  const toml::array* rows = rows_of("baffles");
  if (!rows || rows->empty()) return "";
  double row1 = INFINITY, best = -INFINITY;
  for (const auto& r : *rows)
    if (const auto d = as_number(r.as_table()->get("distance"))) row1 = std::min(row1, *d);
  std::string gauge;
  if (const toml::array* g = rows_of("gauges"))
    for (const auto& x : *g)
      if (const auto d = as_number(x.as_table()->get("distance")); d && *d < row1 && *d > best) {
        best = *d;
        gauge = x.as_table()->get("name")->value_or(std::string());
      }
  return gauge;
}

// Two rules for the critical baffle height, per group of the other parameters: the sweep rule
// (the smallest H beyond which the trend metric stops falling, counting a fall only where it
// exceeds the replicas' spread) and the paper's ratio (the height H* that the pile-up before row
// 1 just reaches, d(H*) = H*, over the companion's approach depth; see overtopping()).
std::string section_critical_height(const StudyData& s) {
  std::string height_axis;
  for (const auto& a : s.axes)
    if (a.starts_with("baffles") && a.ends_with(".height")) height_axis = a;
  if (height_axis.empty()) return "";
  const double tol = s.design.critical_tolerance;
  std::string md = fmt::format(
      "\n## Critical baffle height\n\nTwo rules. **Sweep rule**: the smallest swept H beyond which `{}`{} falls by less "
      "than {:.0f}% per step of its value without baffles (the companion's; of its own value where there is no "
      "companion), so a quantity that tends to zero behind tall baffles can stop falling; a step that falls by more "
      "counts only where it exceeds the replicas' spread (the ranges of the two heights do not overlap); where such a "
      "fall lies within the spread, the spread swamps the trend and no height is named. **The paper's ratio** (Sec. 4.2): baffles are overtopped when the largest depth d at the "
      "gauge before row 1 reaches their height H (d ≥ H; flow between the baffles is not overtopping). The critical "
      "height H* is where d(H) = H, linear in d − H between the tallest overtopped swept height and the next one, "
      "and the ratio is H*/h, with h the approach depth of the companion without baffles at the first row (its "
      "gauge's largest depth); its range is [H* of the depths' minima / h max, H* of their maxima / h min] over the "
      "replicas. (The paper reads it as the depth its tallest baffles held back over h, 0.21 m / 0.08 m; that "
      "reading is given too.)\n\n",
      s.ykey, s.runout_reached ? "" : " (no case put material past the toe, so the front's final distance from the gate stands for run-out)",
      100 * tol);
  const auto groups = groups_along(s, height_axis, false);
  if (groups.empty()) md += "No finished cases yet.\n";
  for (const auto& [g, list] : groups) {
    std::vector<double> xs, ys, lo, hi;
    for (const auto* c : list) {
      xs.push_back(c->values.at(height_axis));
      ys.push_back(c->metric(s.ykey));
      lo.push_back(c->low(s.ykey));
      hi.push_back(c->high(s.ykey));
    }
    // The companion's approach depth, over its replicas.
    const CaseData* comp = nullptr;
    for (const auto* c : s.companions)
      if (c->id == list.front()->companion_id && c->shown) comp = c;
    const std::string hkey = comp ? "gauge." + list.front()->companion_gauge + ".max_depth_m" : "";
    const double h = comp ? comp->metric(hkey) : NAN;
    const double ref = comp ? comp->metric(s.ykey) : NAN;
    const auto k = critical_height(xs, ys, lo, hi, tol, ref);
    const bool spread = std::any_of(list.begin(), list.end(), [](auto* c) { return c->replicas_done > 1; });
    md += fmt::format("- {}: sweep rule{}: ", g.empty() ? "all cases" : g, spread ? "" : " (one run per case: no spread measured)");
    // the scale of a step's fall, as the report prints it
    const std::string of = ref > 0 ? fmt::format("of its value without baffles, {} m", comp->cell(s.ykey)) : "of its own value";
    if (k.index)
      md += fmt::format("critical H = {} m{}: {} falls by less than {:.0f}% ({}) per step beyond it.\n", num(xs[*k.index]),
                        std::isfinite(h) ? fmt::format(" (H/h = {}, h = {} m)", num(xs[*k.index] / h), comp->cell(hkey)) : "",
                        s.ylabel, 100 * tol, of);
    else if (k.swamped)
      md += fmt::format("the replicas' spread swamps the trend: from H = {} to {} m, {} goes from {} to {}, a change within "
                        "the spread; no height is named.\n",
                        num(xs[k.step]), num(xs[k.step + 1]), s.ylabel, list[k.step]->cell(s.ykey),
                        list[k.step + 1]->cell(s.ykey));
    else if (list.size() < 2)
      md += "needs two finished heights.\n";
    else
      md += fmt::format("not reached: {} still falls by more than {:.0f}% ({}) at the tallest baffles, from {} to {} m.\n",
                        s.ylabel, 100 * tol, of, list[list.size() - 2]->cell(s.ykey), list.back()->cell(s.ykey));

    const std::string gauge = upstream_gauge(list.front()->scene);
    md += "  - the paper's ratio: ";
    if (gauge.empty()) {
      md += "not available: the scene needs a gauge before row 1.\n";
      continue;
    }
    if (!std::isfinite(h)) {
      md += "not available: no finished companion (an [eq34] table gives one).\n";
      continue;
    }
    const std::string dkey = "gauge." + gauge + ".max_depth_m";
    std::vector<double> depth, depth_lo, depth_hi;
    for (const auto* c : list) {
      depth.push_back(c->metric(dkey));
      depth_lo.push_back(c->low(dkey));
      depth_hi.push_back(c->high(dkey));
    }
    const auto at = [&](std::size_t i) { return fmt::format("H = {} m (d = {} m)", num(xs[i]), list[i]->cell(dkey)); };
    const std::string reading = fmt::format("; the paper's reading, the tallest case's depth over h: {} / {} = {}",
                                            list.back()->cell(dkey), comp->cell(hkey), num(depth.back() / h));
    const Overtopping o = overtopping(xs, depth);
    if (o.kind == Overtopping::all_overtopped) {
      md += fmt::format("the tallest swept height is overtopped, {}: H* lies above it{}.\n", at(o.below), reading);
      continue;
    }
    if (o.kind == Overtopping::none_overtopped) {
      md += fmt::format("no swept height is overtopped, from {} on: H* lies below it{}.\n", at(0), reading);
      continue;
    }
    const CriticalRatio r = critical_ratio(xs, o, depth_lo, depth_hi, h, comp->low(hkey), comp->high(hkey));
    md += fmt::format("H*/h = {}{}, H* = {} m: overtopped at {}, not at {}; h = {} m{}.\n", num(r.ratio),
                      !std::isfinite(r.lo) ? " (its range leaves the swept heights)"
                      : r.lo < r.hi        ? fmt::format(" ({}–{})", num(r.lo), num(r.hi))
                                           : "",
                      num(o.height), at(o.below), at(o.below + 1), comp->cell(hkey), reading);
  }
  return md;
}

// Baffles against check dams: run-out, the load on one structure, and what passed them.
std::string section_structures(const StudyData& s) {
  const auto non_empty = [](const CaseData& c, const char* key) {
    return c.scene.get(key) && c.scene.get(key)->as_array() && !c.scene.get(key)->as_array()->empty();
  };
  std::vector<std::vector<std::string>> cr;
  for (const auto& c : s.cases) {
    if (!c.shown) continue;
    const bool baffles = non_empty(c, "baffles"), dams = non_empty(c, "check_dams");
    if (!baffles && !dams && c.role != "companion") continue;
    std::string last_plane;
    double far = -INFINITY;
    if (const toml::array* fp = c.scene.get("flow_planes") ? c.scene.get("flow_planes")->as_array() : nullptr)
      for (const auto& p : *fp)
        if (const auto dist = as_number(p.as_table()->get("distance")); dist && *dist > far) {
          far = *dist;
          last_plane = p.as_table()->get("name")->value_or(std::string());
        }
    const double f = max_force(c);
    cr.push_back({"`" + c.id + "`", baffles ? "baffles" : dams ? "check dams" : "none (companion)",
                  c.cell("runout_m"), c.cell(max_force_key), c.width ? num(f / *c.width) : "–",
                  last_plane.empty() ? "–" : c.cell("flow_plane." + last_plane + ".volume_m3"),
                  c.cell("time_to_rest_s")});
  }
  std::string md = "\n## Baffles and check dams\n\n";
  if (cr.empty()) return md + "No case of this study has structures: nothing to compare.\n";
  return md + table_md({"case", "structures", "run-out (m)", "peak force on one structure (N)", "its force per width (N/m)",
                        "volume past the last flow plane (m3)", "time for E_K to reach zero (s)"}, cr);
}

// The trend metric, the peak force with its Eq. 34 band, and the volume past each flow plane,
// against the first axis that every case sets (resolution last).
void plot_trends(const StudyData& s, Plots& plots) {
  std::string trend_axis;
  for (const auto& a : s.axes)
    if (a != "resolution.dx" && std::all_of(s.main_cases.begin(), s.main_cases.end(), [&](auto* c) { return c->values.count(a) > 0; })) {
      trend_axis = a;
      break;
    }
  if (trend_axis.empty() && !s.axes.empty()) trend_axis = s.axes.front();
  if (trend_axis.empty()) return;
  const auto groups = groups_along(s, trend_axis, true);
  if (groups.empty()) return;
  const std::string& name = s.name;
  std::string dat, plot, force_plot, volume_plot;
  int index = 0;
  bool forces = false;
  for (const auto& [g, list] : groups) {
    dat += fmt::format("# {}\n", g.empty() ? "all" : g);
    for (const auto* c : list) {
      const double f = max_force(*c);
      forces = forces || std::isfinite(f);
      dat += fmt::format("{} {} {} {} {}", c->values.at(trend_axis), c->metric(s.ykey), std::isfinite(f) ? num(f) : "nan",
                         c->eq34.size() >= 2 ? num(c->eq34.front()[6]) : "nan", c->eq34.size() >= 2 ? num(c->eq34.back()[6]) : "nan");
      for (const auto& p : s.planes) {  // columns 6, 7, ...: the volume past each flow plane
        const double v = c->metric("flow_plane." + p + ".volume_m3");
        dat += " " + (std::isfinite(v) ? num(v) : std::string("nan"));
      }
      // Then the replicas' range of the trend metric, of the force and of each volume (error bars).
      std::vector<double> ranges{c->low(s.ykey), c->high(s.ykey), c->low(max_force_key), c->high(max_force_key)};
      for (const auto& p : s.planes)
        for (const double v : {c->low("flow_plane." + p + ".volume_m3"), c->high("flow_plane." + p + ".volume_m3")})
          ranges.push_back(v);
      for (const double v : ranges) dat += " " + (std::isfinite(v) ? num(v) : std::string("nan"));
      dat += "\n";
    }
    dat += "\n\n";
    const std::string title = g.empty() ? "cases" : g;
    const std::size_t range = 6 + s.planes.size();  // the first range column
    plot += fmt::format("{}'{}-trend.dat' index {} using 1:2:{}:{} with yerrorlines title '{}'", index ? ", " : "", name,
                        index, range, range + 1, title);
    force_plot += fmt::format("{}'{}-trend.dat' index {} using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 ({})', "
                              "'{}-trend.dat' index {} using 1:3:{}:{} with yerrorlines title 'peak force ({})'",
                              index ? ", " : "", name, index, title, name, index, range + 2, range + 3, title);
    std::size_t column = 6, spread = range + 4;
    for (const auto& p : s.planes) {
      volume_plot += fmt::format("{}'{}-trend.dat' index {} using 1:{}:{}:{} with yerrorlines title 'past {} ({})'",
                                 volume_plot.empty() ? "" : ", ", name, index, column++, spread, spread + 1, p, title);
      spread += 2;
    }
    ++index;
  }
  write_text(plots.dir / (name + "-trend.dat"), dat);
  // Error bars: the replicas' range (none with one run per case).
  // an interim report's cases may have fewer replicas done than the design asks
  const bool all_done = std::all_of(s.main_cases.begin(), s.main_cases.end(),
                                    [](const CaseData* c) { return !c->shown || c->status == "done"; });
  const std::string spread = s.design.replicas <= 1 ? ""
                             : all_done ? fmt::format(", mean and range of {} replicas", s.design.replicas)
                                        : fmt::format(", mean and range of the replicas done (of {})", s.design.replicas);
  std::string gp = png_terminal;
  gp += fmt::format("set output '{}-trend.png'\nset xlabel '{}'\nset ylabel '{} (m){}'\n"
                    "set title '{}: {} against {}'\nplot {}\n", name, axis_label(trend_axis), s.ylabel, spread, name, s.ykey,
                    trend_axis, plot);
  if (forces)
    gp += fmt::format("set output '{}-force.png'\nset ylabel 'peak force on one baffle or dam (N){}'\nset title '{}: peak force on one structure and the Eq. 34 band'\nplot {}\n",
                      name, spread, name, force_plot);
  if (!volume_plot.empty())
    gp += fmt::format("set output '{}-volume.png'\nset ylabel 'volume past the plane at the end (m3){}'\n"
                      "set title '{}: volume past each flow plane'\nplot {}\n", name, spread, name, volume_plot);
  write_text(plots.dir / (name + "-trend.gp"), gp);
  if (!run_gnuplot(plots.dir, name + "-trend.gp")) return;
  plots.images.push_back(fmt::format("{} against {}](plots/{}-trend.png)", s.ykey, trend_axis, name));
  if (forces) plots.images.push_back(fmt::format("peak force against {} with the Eq. 34 band](plots/{}-force.png)", trend_axis, name));
  if (!volume_plot.empty())
    plots.images.push_back(fmt::format("volume past each flow plane against {}](plots/{}-volume.png)", trend_axis, name));
}

// Per case with a series: its energies, and the flow rate at each plane.
void plot_case_series(const StudyData& s, Plots& plots) {
  const std::string& name = s.name;
  for (const auto& c : s.cases) {
    if (c.series.empty() || !std::filesystem::exists(c.series)) continue;
    const auto t = read_series(c.series, "time");
    const auto ek = read_series(c.series, "kinetic_energy"), ep = read_series(c.series, "potential_energy"),
               ed = read_series(c.series, "dissipated_energy");
    if (!t || !ek || !ep || !ed) continue;
    std::string dat = "# time E_K E_P E_D\n";
    for (std::size_t i = 0; i < t->size() && i < ek->size() && i < ep->size() && i < ed->size(); ++i)
      dat += fmt::format("{} {} {} {}\n", (*t)[i], (*ek)[i], (*ep)[i], (*ed)[i]);
    const std::string stem = fmt::format("{}-energy-{}", name, c.id);
    write_text(plots.dir / (stem + ".dat"), dat);
    std::string gp = png_terminal;
    gp += fmt::format("set output '{0}.png'\nset xlabel 'time (s)'\nset ylabel 'energy (J)'\n"
                      "set title 'case {1}: energies'\nplot '{0}.dat' using 1:2 with lines title 'E_K', "
                      "'{0}.dat' using 1:3 with lines title 'E_P', '{0}.dat' using 1:4 with lines title 'E_D'\n", stem, c.id);
    const auto planes_here = list_group(c.series, "flow_planes");
    if (!planes_here.empty()) {
      std::string fdat, fplot;
      for (std::size_t p = 0; p < planes_here.size(); ++p) {
        const auto q = read_series(c.series, "flow_planes/" + planes_here[p] + "/rate");
        fdat += fmt::format("# {}\n", planes_here[p]);
        for (std::size_t i = 0; q && i < q->size() && i < t->size(); ++i) fdat += fmt::format("{} {}\n", (*t)[i], (*q)[i]);
        fdat += "\n\n";
        fplot += fmt::format("{}'{}-flow-{}.dat' index {} using 1:2 with lines title '{}'", p ? ", " : "", name, c.id, p, planes_here[p]);
      }
      write_text(plots.dir / fmt::format("{}-flow-{}.dat", name, c.id), fdat);
      gp += fmt::format("set output '{}-flow-{}.png'\nset ylabel 'flow rate (m3/s)'\nset title 'case {}: flow rate at each plane'\nplot {}\n",
                        name, c.id, c.id, fplot);
    }
    write_text(plots.dir / (stem + ".gp"), gp);
    if (run_gnuplot(plots.dir, stem + ".gp")) {
      plots.images.push_back(fmt::format("energies of case {}](plots/{}.png)", c.id, stem));
      if (!planes_here.empty()) plots.images.push_back(fmt::format("flow rates of case {}](plots/{}-flow-{}.png)", c.id, name, c.id));
    }
  }
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  for (std::size_t a = 0, b; a <= line.size(); a = b + 1) {
    b = std::min(line.find(',', a), line.size());
    out.push_back(line.substr(a, b - a));
  }
  return out;
}

// What each step cost over the run: timing.csv beside each main case's series (replica 0), its
// ms per step against simulated time, one line per case. A run continued from a checkpoint
// repeats the intervals after it; the later rows replace the earlier ones.
void plot_cost(const StudyData& s, Plots& plots) {
  const std::string& name = s.name;
  std::string dat, plot;
  int index = 0;
  for (const auto* c : s.main_cases) {
    if (c->series.empty()) continue;
    std::ifstream in(std::filesystem::path(c->series).parent_path() / "timing.csv");
    std::string line;
    if (!in || !std::getline(in, line)) continue;
    const std::vector<std::string> head = split_csv(line);
    const auto col = [&](const char* k) { return std::find(head.begin(), head.end(), k) - head.begin(); };
    const std::size_t it = col("t_s"), im = col("ms_per_step");
    if (it >= head.size() || im >= head.size()) continue;
    std::vector<std::pair<double, double>> rows;
    while (std::getline(in, line)) {
      std::vector<double> v;
      for (const auto& f : split_csv(line)) v.push_back(std::strtod(f.c_str(), nullptr));
      if (v.size() <= std::max(it, im)) continue;
      while (!rows.empty() && rows.back().first >= v[it]) rows.pop_back();
      rows.emplace_back(v[it], v[im]);
    }
    if (rows.empty()) continue;
    dat += fmt::format("# {}\n", c->id);
    for (const auto& [t, ms] : rows) dat += fmt::format("{} {}\n", t, ms);
    dat += "\n\n";
    const std::string what = label(*c, s.axes, "", true);
    plot += fmt::format("{}'{}-cost.dat' index {} using 1:2 with lines title '{}'", index ? ", " : "", name, index,
                        gnuplot_quoted(what.empty() ? c->id : what));
    ++index;
  }
  if (index == 0) return;
  write_text(plots.dir / (name + "-cost.dat"), dat);
  write_text(plots.dir / (name + "-cost.gp"),
             std::string(png_terminal) +
                 fmt::format("set output '{0}-cost.png'\nset key inside top right\nset xlabel 'simulated time (s)'\n"
                             "set ylabel 'wall time per step (ms)'\nset title '{0}: wall time per step (at the load of each run)'\n"
                             "plot {1}\n", name, plot));
  if (run_gnuplot(plots.dir, name + "-cost.gp")) plots.images.push_back(fmt::format("wall time per step over the run](plots/{}-cost.png)", name));
}

// The design values, which a numerics setting must not move and the error plot shows: run-out
// and front, each gauge's depth and front speed, each structure's impact and static load, each
// flow plane's volume, the time to rest and E_D/E_P(0).
bool is_design_value(const std::string& k) {
  if (k == "runout_m" || k == "front_position_m" || k == "time_to_rest_s" || k == energy_ratio_key) return true;
  if (k.starts_with("gauge.")) return k.ends_with(".max_depth_m") || k.ends_with(".front_velocity_mps");
  if (k.starts_with("structure.")) return k.ends_with(".impact_force_n") || k.ends_with(".static_force_n");
  return k.starts_with("flow_plane.") && k.ends_with(".volume_m3");
}

// A point of the error-against-wall-time plot off the convergence lines: one numerics setting's
// error in one design value. `colour` is the linetype of that value's line.
struct ErrorPoint {
  std::string block;  // the data file's block: "# label\nwall error\n\n\n"
  int colour = 1, point_type = 4;
  std::string title;  // empty: no legend entry
};

// The cases that solve a convergence group's scene at one of its Δx with other numerics, each
// design value of the error plot (`shown`: metric, Richardson value) as its error against the
// group's Richardson value, beside the group's own run at that Δx: what a cheaper or dearer
// setting costs in accuracy, on the same scale as a coarser or finer Δx.
std::string numerics_points_table(const StudyData& s, const std::vector<const CaseData*>& group,
                                  const std::vector<const CaseData*>& others,
                                  const std::vector<std::pair<std::string, double>>& shown,
                                  const std::vector<int>& colour_of_metric, std::vector<ErrorPoint>& points) {
  if (others.empty() || shown.empty()) return "";
  const std::string dx = "resolution.dx";
  std::vector<std::string> numerics;
  for (const auto& a : s.axes)
    if (is_numerics_axis(a)) numerics.push_back(a);
  auto error = [](const CaseData& c, const std::string& k, double ext) { return (c.metric(k) - ext) / std::abs(ext); };
  std::string md = "#### Numerics against the Richardson values\n\n"
                   "The cases that solve this scene at one of its Δx with other numerics: each design value's error "
                   "against the Richardson value above (drawn as points in the error plot, in the colour of the value's "
                   "line), beside this group's own run at that Δx. Speed-up: that run's wall time over the case's.\n\n";
  std::vector<std::string> head{"case", "numerics", "Δx", "wall time (s)", "speed-up (wall)"};
  for (const auto& [k, ext] : shown) head.push_back("`" + k + "` error");
  std::vector<std::vector<std::string>> rows;
  auto row = [&](const CaseData& c, const CaseData& own, const std::string& tag) {
    std::vector<std::string> r{"`" + c.id + "`" + tag, label(c, numerics, "", false), num(c.values.at(dx)), num(c.wall),
                               num(own.wall / c.wall)};
    for (const auto& [k, ext] : shown) r.push_back(c.m.count(k) ? fmt::format("{:+.2g}%", 100 * error(c, k, ext)) : "–");
    rows.push_back(std::move(r));
  };
  static constexpr int point_types[] = {4, 6, 8, 10, 12};
  std::set<double> levels;
  for (const auto* c : others) levels.insert(c->values.at(dx));
  for (const auto* own : group)
    if (levels.count(own->values.at(dx))) row(*own, *own, " (this group)");
  for (std::size_t j = 0; j < others.size(); ++j) {
    const CaseData& c = *others[j];
    const CaseData& own = **std::find_if(group.begin(), group.end(), [&](auto* g) { return g->values.at(dx) == c.values.at(dx); });
    row(c, own, "");
    std::vector<std::string> changed;
    for (const auto& a : numerics)
      if (c.params.count(a) != own.params.count(a) || (c.params.count(a) && c.params.at(a) != own.params.at(a))) changed.push_back(a);
    const std::string setting = label(c, changed.empty() ? numerics : changed, "", true);
    bool titled = false;
    for (std::size_t i = 0; i < shown.size(); ++i) {
      const auto& [k, ext] = shown[i];
      if (!c.m.count(k)) continue;
      points.push_back({fmt::format("# {} {} ({})\n{} {}\n\n\n", c.id, setting, k, c.wall, std::abs(error(c, k, ext))),
                        colour_of_metric[i], point_types[j % std::size(point_types)],
                        titled ? "" : fmt::format("{} at dx={}", setting, num(c.values.at(dx)))});
      titled = true;
    }
  }
  return md + table_md(head, rows) + "\n";
}

// Richardson extrapolation, the GCI and the asymptotic-range verdict of every result over the
// three finest Δx of each group, with the replicas' ranges and each level's wall time; and the
// error against wall time of each design value in the asymptotic range (else of each whose
// differences keep their sign, else of the first metric that extrapolates).
std::string section_convergence(const StudyData& s, Plots& plots) {
  const std::string dx = "resolution.dx";
  if (std::find(s.axes.begin(), s.axes.end(), dx) == s.axes.end()) return "";
  const std::string& name = s.name;
  std::string md = "\n## Convergence in Δx\n\n";
  std::string err_dat, err_plot;
  std::vector<ErrorPoint> points;
  int index = 0;
  const auto groups = groups_along(s, dx, false);
  // A case of a group with fewer than 3 resolutions that shares a full group's scene (every axis
  // but dx and the numerics) and one of its Δx is one of that group's numerics points: its error
  // is measured against that group's Richardson values.
  const auto scene = scene_axes(s.axes);
  auto numerics_points = [&](const std::vector<const CaseData*>& full) {
    std::vector<const CaseData*> out;
    for (const auto& [g, list] : groups)
      if (list.size() < 3)
        for (const auto* c : list)
          if (label(*c, scene, dx, false) == label(*full.front(), scene, dx, false) &&
              std::any_of(full.begin(), full.end(), [&](auto* f) { return f->values.at(dx) == c->values.at(dx); }))
            out.push_back(c);
    return out;
  };
  std::map<std::string, std::vector<const CaseData*>> points_of;  // per full group
  std::set<const CaseData*> placed;
  for (const auto& [g, list] : groups)
    if (list.size() >= 3)
      for (const auto* c : points_of[g] = numerics_points(list)) placed.insert(c);
  const std::size_t full_groups = points_of.size();
  for (const auto& [g, list] : groups) {
    if (list.size() < 3 && std::all_of(list.begin(), list.end(), [&](auto* c) { return placed.count(c) > 0; })) continue;
    md += fmt::format("### {}\n\n", g.empty() ? "all cases" : g);
    if (list.size() < 3) {
      md += fmt::format("{} finished resolutions: Richardson extrapolation needs 3.\n\n", list.size());
      continue;
    }
    std::vector<std::string> h{"metric"};
    for (const auto* c : list) h.push_back(fmt::format("Δx = {}", num(c->values.at(dx))));
    const bool replicas = std::any_of(list.begin(), list.end(), [](const CaseData* c) { return c->replicas_done > 1; });
    for (const char* col : {"order p", "asymptotic", "extrapolated", "GCI (finest)"}) h.push_back(col);
    if (replicas) h.push_back("replicas ± (finest)");
    std::vector<std::vector<std::string>> cr;
    std::string first_metric;
    double first_ext = NAN;
    // design values (metric, Richardson value) in the asymptotic range, and the rest that do not oscillate
    std::vector<std::pair<std::string, double>> shown, pre_asymptotic;
    for (const auto& [k, v] : list.front()->m) {
      if (!is_result(k) || !std::all_of(list.begin(), list.end(), [&](auto* c) { return c->m.count(k) > 0; })) continue;
      std::vector<std::string> r{"`" + k + "`"};
      for (const auto* c : list) r.push_back(c->cell(k));
      const auto rr = richardson(list[0]->values.at(dx), list[0]->metric(k), list[1]->values.at(dx), list[1]->metric(k),
                                 list[2]->values.at(dx), list[2]->metric(k));
      if (rr) {
        r.push_back(num(rr->order));
        r.push_back(asymptotic_range(*rr));
        r.push_back(num(rr->extrapolated));
        r.push_back(fmt::format("{:.2g}%", 100 * rr->gci_fine));
        if (first_metric.empty() && std::isfinite(rr->extrapolated) && rr->extrapolated != 0) {
          first_metric = k;
          first_ext = rr->extrapolated;
        }
        if (is_design_value(k) && !rr->oscillatory && std::isfinite(rr->extrapolated) && rr->extrapolated != 0)
          (asymptotic_range(*rr) == "yes" ? shown : pre_asymptotic).emplace_back(k, rr->extrapolated);
      } else {
        for (int i = 0; i < 4; ++i) r.push_back("–");
      }
      if (replicas) {
        const CaseData& f = *list.front();
        const double v = f.metric(k), half = 0.5 * (f.high(k) - f.low(k));
        r.push_back(f.replicas_done > 1 && std::isfinite(v) && v != 0 ? fmt::format("{:.2g}%", 100 * half / std::abs(v)) : "–");
      }
      cr.push_back(std::move(r));
    }
    // what each level cost, and what one more refinement by the finest ratio would
    std::vector<std::string> cost{"wall time (s)"};
    for (const auto* c : list) cost.push_back(num(c->wall));
    cost.resize(h.size());
    cr.push_back(std::move(cost));
    md += table_md(h, cr) + "\n";
    md += "Asymptotic: the three finest resolutions are in the asymptotic range, where the Richardson value and the GCI "
          "(Celik et al. 2008) can be trusted: the differences keep their sign (else *oscillating*) and the observed "
          "order p lies in [0.5, 2.5] (the kernel's order is 2 with h = k Δx; below 0.5 the extrapolation is several "
          "times the last difference). A structure the flow did not reach at one Δx has 0 there.";
    if (replicas) md += " Replicas ±: the half-range of the finest Δx's replicas, in % of their mean.";
    md += "\n\n";
    // The next level's cost from the growth of the work (particle-steps), at the finest level's
    // rate: the levels may have run at different loads, so the growth of their wall times is not
    // the growth of the work.
    const double r21 = list[1]->values.at(dx) / list[0]->values.at(dx);
    const auto work = [](const CaseData* c) { return c->metric("particles") * c->metric("steps"); };
    const double growth = work(list[0]) / work(list[1]);
    if (list[0]->wall > 0 && std::isfinite(growth) && growth > 0 && r21 > 1)
      md += fmt::format("Cost: the finest Δx took {} ({} particle-steps, {} times Δx = {}; at {} M particle-steps/s). "
                        "One more refinement by the same ratio ({}) to Δx = {} would take about {} at that rate, "
                        "if the work grows by the same factor.\n\n",
                        list[0]->wall < 60 ? num(list[0]->wall) + " s" : fmt::format("{} s, {}", num(list[0]->wall), duration(list[0]->wall)),
                        num(work(list[0])), num(growth), num(list[1]->values.at(dx)),
                        num(work(list[0]) / list[0]->wall / 1e6), num(r21), num(list[0]->values.at(dx) / r21),
                        duration(list[0]->wall * growth));
    if (shown.empty()) shown = pre_asymptotic;
    if (shown.empty() && !first_metric.empty()) shown.emplace_back(first_metric, first_ext);
    std::vector<int> line_of_metric;
    for (const auto& [metric, ext] : shown) {
      err_dat += fmt::format("# {} ({})\n", g.empty() ? "all" : g, metric);
      for (const auto* c : list) err_dat += fmt::format("{} {}\n", c->wall, std::abs(c->metric(metric) - ext) / std::abs(ext));
      err_dat += "\n\n";
      err_plot += fmt::format("{}'{}-error.dat' index {} using 1:2 with linespoints title '{}{}{}'", index ? ", " : "", name,
                              index, metric, g.empty() || full_groups < 2 ? "" : " ", full_groups < 2 ? "" : g);
      line_of_metric.push_back(++index);  // gnuplot's linetype of this line: its colour
    }
    md += numerics_points_table(s, list, points_of.at(g), shown, line_of_metric, points);
  }
  // The numerics points after every line, so that the lines keep gnuplot's automatic colours
  // and the data file's blocks of the lines keep their indices.
  for (const auto& p : points) {
    err_dat += p.block;
    err_plot += fmt::format(", '{}-error.dat' index {} using 1:2 with points lc {} pt {} ps 1.5 {}", name, index++, p.colour,
                            p.point_type, p.title.empty() ? std::string("notitle") : "title '" + p.title + "'");
  }
  if (index > 0) {
    write_text(plots.dir / (name + "-error.dat"), err_dat);
    write_text(plots.dir / (name + "-error.gp"),
               std::string(png_terminal) +
                   fmt::format("set output '{}-error.png'\nset key below horizontal\nset logscale xy\nset xlabel 'wall time (s)'\nset ylabel "
                               "'relative error against the Richardson value (-)'\n"
                               "set title '{}: error against wall time'\nplot {}\n", name, name, err_plot));
    if (run_gnuplot(plots.dir, name + "-error.gp")) plots.images.push_back(fmt::format("error against wall time](plots/{}-error.png)", name));
  }
  return md;
}

// Numerics against cost, when the design varies numerics.* keys: each case's change of every
// design value against the first case (the reference: the paper's settings), beside its
// speed-up in steps and in wall time and beside the replicas' spread. A change is inside the
// spread when the two cases' replica ranges overlap; a case inside on every value is a free
// speed-up.
std::string section_numerics(const StudyData& s) {
  if (std::none_of(s.axes.begin(), s.axes.end(), is_numerics_axis)) return "";
  // the cases that solve the reference's scene (a design may also sweep Δx or the scene)
  const auto scene = scene_axes(s.axes);
  std::vector<const CaseData*> done;
  std::size_t other_scenes = 0;
  for (const auto* c : s.main_cases)
    if (c->shown) {
      if (label(*c, scene, "", false) == label(*s.main_cases.front(), scene, "", false)) done.push_back(c);
      else ++other_scenes;
    }
  std::string md = "\n## Numerics against cost\n\n";
  if (done.size() < 2 || done.front() != s.main_cases.front()) {
    md += other_scenes == 0 ? "The reference (the design's first case) and at least one other case must be done.\n"
                            : fmt::format("The reference (the design's first case) and at least one other case at its {} "
                                          "must be done.\n", label(*s.main_cases.front(), scene, "", false));
    return md;
  }
  const CaseData& ref = *done.front();
  std::vector<std::string> keys;
  for (const auto& [k, v] : ref.m)
    if (is_design_value(k) && std::isfinite(v) && v != 0) keys.push_back(k);
  const bool spread = s.design.replicas > 1;
  auto half_range = [](const CaseData& c, const std::string& k) { return 0.5 * (c.high(k) - c.low(k)); };
  auto overlap = [&](const CaseData& c, const std::string& k) {
    return std::abs(c.metric(k) - ref.metric(k)) <= half_range(c, k) + half_range(ref, k);
  };
  md += fmt::format(
      "Each case against the reference `{}` ({}): the change of each design value's mean, in % of the reference's. "
      "Speed-up: the reference's steps (and mean wall time) over the case's.",
      ref.id, label(ref, s.axes, "", false));
  if (other_scenes > 0)
    md += fmt::format(" Only the cases at the reference's {} are compared; {} other cases are not.", label(ref, scene, "", false),
                      other_scenes);
  md += spread ? fmt::format(" The spread row gives each value's replica half-range in the reference ({} replicas); a "
                             "change marked * lies outside the spread (the two cases' replica ranges do not overlap).\n\n",
                             s.design.replicas)
               : " The design has no replicas, so no change can be told from noise: the changes are printed without a "
                 "verdict.\n\n";
  std::vector<std::string> head{"case"};
  for (const auto& a : s.axes) head.push_back("`" + a + "`");
  for (const char* h : {"speed-up (steps)", "speed-up (wall)"}) head.push_back(h);
  for (const auto& k : keys) head.push_back(k == energy_ratio_key ? "E_D/E_P(0)" : "`" + k + "`");
  if (spread) head.push_back("verdict");
  std::vector<std::vector<std::string>> rows;
  {
    std::vector<std::string> r{"`" + ref.id + "` (reference)"};
    for (const auto& a : s.axes) r.push_back(ref.params.count(a) ? ref.params.at(a) : "");
    r.push_back("1");
    r.push_back("1");
    for (const auto& k : keys) r.push_back(ref.cell(k));
    if (spread) r.push_back("");
    rows.push_back(std::move(r));
  }
  if (spread) {
    std::vector<std::string> r{"spread (±, reference)"};
    for (std::size_t i = 0; i < s.axes.size() + 2; ++i) r.push_back("");
    for (const auto& k : keys) r.push_back(fmt::format("{:.2g}%", 100 * half_range(ref, k) / std::abs(ref.metric(k))));
    r.push_back("");
    rows.push_back(std::move(r));
  }
  std::vector<std::string> free;
  for (std::size_t i = 1; i < done.size(); ++i) {
    const CaseData& c = *done[i];
    std::vector<std::string> r{"`" + c.id + "`"};
    for (const auto& a : s.axes) r.push_back(c.params.count(a) ? c.params.at(a) : "");
    r.push_back(num(ref.metric("steps") / c.metric("steps")));
    r.push_back(num(ref.wall / c.wall));
    std::vector<std::string> outside;
    for (const auto& k : keys) {
      const double change = 100 * (c.metric(k) - ref.metric(k)) / std::abs(ref.metric(k));
      const bool in = overlap(c, k);
      if (spread && !in) outside.push_back("`" + k + "`");
      r.push_back(fmt::format("{:+.2g}%{}", change, spread && !in ? " *" : ""));
    }
    if (spread) {
      r.push_back(outside.empty() ? "inside the spread" : fmt::format("outside on {} of {}", outside.size(), keys.size()));
      if (outside.empty()) free.push_back(fmt::format("`{}` ({})", c.id, label(c, s.axes, "", false)));
    }
    rows.push_back(std::move(r));
  }
  md += table_md(head, rows) + "\n";
  if (spread)
    md += free.empty() ? "No setting stays inside the spread on every design value: none is a free speed-up.\n"
                       : "A free speed-up (every design value inside the spread): " +
                             std::accumulate(std::next(free.begin()), free.end(), free.front(),
                                             [](std::string a, const std::string& b) { return a + ", " + b; }) +
                             ".\n";
  return md;
}

// The pressure profile on row 1 (its first baffle, or the first dam) at the sample of its peak force.
std::string section_pressure(const StudyData& s, Plots& plots) {
  const std::string& name = s.name;
  std::string dat, plot;
  std::vector<std::vector<std::string>> pr;
  std::vector<std::string> unloaded;
  int index = 0;
  for (const auto& c : s.cases) {
    if (!c.shown || c.series.empty() || !std::filesystem::exists(c.series)) continue;
    const std::string structure = profiled_structure(c.series);
    if (structure.empty()) continue;
    const auto prof = pressure_profile(c.series, structure);
    if (!prof) continue;
    if (!(prof->force > 0)) {  // nothing reached it: no profile to show
      unloaded.push_back(fmt::format("`{}` ({})", c.id, structure));
      continue;
    }
    std::string params;
    for (const auto& a : s.axes)
      if (c.params.count(a)) params += fmt::format("{}{}={}", params.empty() ? "" : " ", a, c.params.at(a));
    dat += fmt::format("# case {} {} {} t={}\n# pressure_kpa height_m\n", c.id, params, structure, prof->time);
    const std::size_t top = prof->peak();
    for (std::size_t k = 0; k < prof->height.size(); ++k)
      dat += fmt::format("{:.6g} {:.6g}\n", prof->pressure[k] / 1000.0, prof->height[k]);
    dat += "\n\n";
    // The legend names the parameters (the table beside it the case), short enough not to squeeze the axes.
    plot += fmt::format("{}'{}-pressure.dat' index {} using 1:2 with linespoints title '{} (t = {} s)'", index ? ", " : "",
                        name, index, gnuplot_quoted(params.empty() ? c.id : params), num(prof->time));
    pr.push_back({"`" + c.id + "`", params.empty() ? c.role : params, "`" + structure + "`", num(prof->time), num(prof->force),
                  num(prof->pressure[top] / 1000.0), num(prof->height[top]), num(prof->height.back())});
    ++index;
  }
  std::string md;
  if (index > 0 || !unloaded.empty()) {
    md += fmt::format("\n## Pressure on row 1 at peak force\n\nThe pressure lattice on the upstream face of row 1's first baffle "
          "(or of the first check dam), averaged across the face at each height, at the sample of that structure's "
          "largest force (series.h5{}).\n\n", s.design.replicas > 1 ? " of replica 0: a profile is one run's, no spread" : "");
    if (index > 0)
      md += table_md({"case", "parameters", "structure", "time of peak force (s)", "force (N)", "largest pressure (kPa)",
                      "at height (m)", "top lattice point (m)"}, pr);
    for (const auto& u : unloaded) md += fmt::format("- {}: no load at any sample (the flow did not reach it).\n", u);
  }
  if (index > 0) {
    write_text(plots.dir / (name + "-pressure.dat"), dat);
    write_text(plots.dir / (name + "-pressure.gp"),
               std::string(png_terminal) +
                   fmt::format("set output '{}-pressure.png'\nset xlabel 'pressure (kPa)'\nset ylabel 'height above the bed (m)'\n"
                               "set title '{}: pressure on row 1 at peak force'\nplot {}\n",
                               name, name, plot));
    if (run_gnuplot(plots.dir, name + "-pressure.gp"))
      plots.images.push_back(fmt::format("pressure profile on row 1 at peak force](plots/{}-pressure.png)", name));
  }
  return md;
}

// Pictures of the flow from each case's particles.h5 (replica 0).
//
// The structures of a flume scene as boxes over the unfolded floor: along it from the upstream
// face, across it (a dam spans the width), up to the height.
struct Box {
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0, height = 0;
};
std::vector<Box> structure_boxes(const toml::table& scene) {
  std::vector<Box> out;
  const double width = as_number(scene.at_path("flume.width").node()).value_or(0.0);
  const auto rows = [&](const char* key) {
    const toml::node* n = scene.get(key);
    return n && n->as_array() ? n->as_array() : nullptr;
  };
  const auto get = [](const toml::table& t, const char* k) { return as_number(t.get(k)).value_or(0.0); };
  if (const toml::array* b = rows("baffles"))
    for (const auto& r : *b) {
      const toml::table& t = *r.as_table();
      const double x = get(t, "distance"), w = get(t, "width");
      if (const toml::array* centres = t.get("centres") ? t.get("centres")->as_array() : nullptr)
        for (const auto& y : *centres) {
          const double yc = as_number(&y).value_or(0.0);
          // a baffle on a side wall is half inside the flume
          out.push_back({x, x + get(t, "thickness"), std::max(0.0, yc - w / 2), std::min(width, yc + w / 2), get(t, "height")});
        }
    }
  if (const toml::array* d = rows("check_dams"))
    for (const auto& r : *d) {
      const toml::table& t = *r.as_table();
      out.push_back({get(t, "distance"), get(t, "distance") + get(t, "thickness"), 0.0, width, get(t, "height")});
    }
  return out;
}

// What a case's pictures need: its particles.h5, the model it ran and the mass of one particle.
struct CaseView {
  const CaseData* c = nullptr;
  std::string particles, title;
  std::vector<SnapshotIndex> snapshots;
  bool plane_strain = false;
  int strips = 1;
  double width = 0, dx = 0, mass = 0, toe = NAN;
  Floor floor;
  std::vector<Box> boxes;
};

std::optional<CaseView> case_view(const CaseData& c, const std::vector<std::string>& axes) {
  if (!c.shown || c.series.empty()) return std::nullopt;
  CaseView v;
  v.c = &c;
  v.particles = (std::filesystem::path(c.series).parent_path() / "particles.h5").string();
  v.snapshots = list_snapshots(v.particles);
  const auto own = [&](const char* k) {
    const auto it = c.own.find(k);
    return it == c.own.end() ? NAN : it->second;
  };
  const auto kind = c.text.find("model.kind");
  if (v.snapshots.empty() || kind == c.text.end()) return std::nullopt;
  const bool flume = c.scene.get("flume") != nullptr;
  v.width = as_number(c.scene.at_path(flume ? "flume.width" : "tank.width").node()).value_or(0.0);
  v.dx = as_number(c.scene.at_path("resolution.dx").node()).value_or(0.0);
  v.plane_strain = kind->second == "2d";
  const double fraction = own("model.width_fraction");
  if (kind->second == "strip") v.strips = static_cast<int>(std::lround(1.0 / fraction));
  if (flume) {
    v.toe = as_number(c.scene.at_path("flume.length").node()).value_or(NAN);
    v.floor = Floor{v.toe, as_number(c.scene.at_path("flume.slope").node()).value_or(0.0) * std::numbers::pi / 180.0};
    v.boxes = structure_boxes(c.scene);
  }
  // Every particle has the same mass; the summary's initial mass is the whole flume's (the
  // simulated part scaled by the width it stands for: W / strip width, or W in plane strain).
  const double scale = v.plane_strain ? (flume ? v.width : 1.0) : 1.0 / fraction;
  v.mass = own("mass_initial_kg") / scale / own("particles");
  if (!(v.mass > 0) || !(v.dx > 0) || (!v.plane_strain && !(v.width > 0))) return std::nullopt;
  const std::string params = label(c, axes, "", false);
  v.title = c.role == "companion" ? fmt::format("{} (companion, no structures)", c.id)
                                  : params.empty() ? c.id : fmt::format("{} ({})", c.id, params);
  return v;
}

// Along the unfolded floor: the particles' extent.
std::array<double, 2> extent(const ParticleSnapshot& p, const Floor& floor) {
  std::array<double, 2> e{INFINITY, -INFINITY};
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double a = floor.unfold(p.pos[3 * i], p.pos[3 * i + 2])[0];
    e = {std::min(e[0], a), std::max(e[1], a)};
  }
  return e;
}

// The structures (grey), the gate and the toe (dashed) as gnuplot objects; `plan`: over (x, y),
// else over (x, z) from the floor to each structure's height, behind the particles (those
// between the baffles of a row stay visible).
std::string draw_structures(const CaseView& v, bool plan, double x0, double x1) {
  std::string gp;
  for (const Box& b : v.boxes)
    gp += fmt::format("set object rect from {:.6g},{:.6g} to {:.6g},{:.6g} fc rgb '#505050' fs solid 1.0 border lc rgb 'black' {}\n",
                      b.x0, plan ? b.y0 : 0.0, b.x1, plan ? b.y1 : b.height, plan ? "front" : "back");
  for (const auto& [x, name] : {std::pair{0.0, "gate"}, std::pair{v.toe, "toe"}})
    if (x > x0 && x < x1)
      gp += fmt::format("set arrow from {0:.6g}, graph 0 to {0:.6g}, graph 1 nohead dt 2 lc rgb 'gray30' front\n"
                        "set label '{1}' at {0:.6g}, graph 1 offset 0.3,-1 tc rgb 'gray30' front\n", x, name);
  return gp;
}


const char* viridis = "set palette defined (0 '#440154', 1 '#3b528b', 2 '#21918c', 3 '#5ec962', 4 '#fde725')\n";
const char* along_label = "set xlabel 'distance along the floor from the gate (m)'\n";

// The last snapshot's deposit over [x0, x1] as gnuplot data: "x y thickness" per cell (rows
// of constant y; an empty cell NaN, not drawn) or, in plane strain, "x thickness".
std::string deposit_dat(const CaseView& v, const Deposit& d) {
  std::string dat = fmt::format("# case {} deposit thickness (m), cells {:.6g} m along the floor\n", v.c->id, d.cell);
  const double dy = v.plane_strain ? 0.0 : v.width / static_cast<double>(d.ny);
  for (std::size_t iy = 0; iy < d.ny; ++iy) {
    for (std::size_t ix = 0; ix < d.nx; ++ix) {
      const double x = d.x0 + (ix + 0.5) * d.cell, h = d.at(ix, iy);
      if (v.plane_strain) dat += fmt::format("{:.6g} {:.6g}\n", x, h);
      else dat += h > 0 ? fmt::format("{:.6g} {:.6g} {:.6g}\n", x, (iy + 0.5) * dy, h) : fmt::format("{:.6g} {:.6g} NaN\n", x, (iy + 0.5) * dy);
    }
    dat += "\n";
  }
  return dat;
}

// A plan view's axes, colour scale and structures (the deposit's picture and one panel of the page of all).
std::string plan_axes(const CaseView& v, double x0, double x1, double top) {
  std::string gp = fmt::format("set xrange [{:.6g}:{:.6g}]\nset yrange [0:{:.6g}]\nset cbrange [0:{:.6g}]\n", x0, x1, v.width, top);
  gp += std::string(viridis) + "set cblabel 'deposit thickness (m)'\nset ylabel 'y across (m)'\n";
  return gp + draw_structures(v, true, x0, x1);
}

std::string model_note(const CaseView& v) {
  if (v.plane_strain) return "plane strain: uniform across the width";
  if (v.strips > 1) return fmt::format("mirror strip of 1/{} of the width, reflected to the full width", v.strips);
  return "full width";
}

std::string section_pictures(const StudyData& s, Plots& plots) {
  const std::string& name = s.name;
  std::vector<CaseView> views;
  for (const auto& c : s.cases)
    if (auto v = case_view(c, s.axes)) views.push_back(std::move(*v));
  if (views.empty()) return "";
  // One range along the floor and one colour scale for every deposit: the particles at the end
  // and the structures, a cell beyond.
  std::vector<ParticleSnapshot> last;
  double lo = INFINITY, hi = -INFINITY, cell = 0;
  for (const auto& v : views) {
    auto p = read_snapshot(v.particles, v.snapshots.back().group);
    last.push_back(p ? std::move(*p) : ParticleSnapshot{});
    const auto e = extent(last.back(), v.floor);
    lo = std::min(lo, e[0]);
    hi = std::max(hi, e[1]);
    for (const Box& b : v.boxes) {
      lo = std::min(lo, b.x0);
      hi = std::max(hi, b.x1);
    }
    cell = std::max(cell, 2 * v.dx);
  }
  lo = cell * std::floor(lo / cell - 1);
  hi = cell * std::ceil(hi / cell + 1);
  std::vector<Deposit> deposits;
  double top = 0;
  for (std::size_t k = 0; k < views.size(); ++k) {
    const CaseView& v = views[k];
    deposits.push_back(deposit(last[k], v.floor, v.mass, 2 * v.dx, lo, hi, v.plane_strain, v.width, v.strips));
    for (const double h : deposits.back().thickness) top = std::max(top, h);
  }
  if (!(top > 0)) top = 1e-3;
  std::string md = fmt::format(
      "\n## Deposits and side views\n\nFrom each case's particles.h5 (replica 0). **Deposit**: the last snapshot's "
      "thickness, the volumes m/ρ of the particles in each cell of 2 Δx over the cell's area (a thickness of "
      "material, not the top height), in plan over the floor unfolded: the distance along the floor from the gate "
      "(the slope, then the run-out region past the toe) and y across; the width is stretched. Structures grey, "
      "gate and toe dashed; one colour scale (0–{} m) in every case. A plane-strain case is a profile along the floor. "
      "**Side view**: the snapshot nearest to the time of row 1's largest load (series.h5; the first check dam "
      "where there are no baffles, the largest kinetic energy without structures), every particle at its distance "
      "along the floor and height above it, coloured by speed; the height is stretched.\n",
      num(top));
  std::vector<std::string> plan_cases;
  for (std::size_t k = 0; k < views.size(); ++k) {
    const CaseView& v = views[k];
    const Deposit& d = deposits[k];
    const std::string stem = fmt::format("{}-deposit-{}", name, v.c->id);
    write_text(plots.dir / (stem + ".dat"), deposit_dat(v, d));
    std::string gp = fmt::format("set terminal png size 1000,{} font ',10' noenhanced\nset output '{}.png'\n",
                                 v.plane_strain ? 400 : 330, stem);
    gp += fmt::format("set title 'case {}: deposit at t = {} s ({})'\n", gnuplot_quoted(v.title), num(last[k].time), model_note(v)) + along_label;
    if (v.plane_strain) {
      double h_max = top;
      for (const Box& b : v.boxes) h_max = std::max(h_max, b.height);
      gp += fmt::format("set xrange [{:.6g}:{:.6g}]\nset yrange [0:{:.6g}]\nset ylabel 'deposit thickness (m)'\nset grid\n", lo, hi, 1.15 * h_max) + draw_structures(v, false, lo, hi);
      gp += fmt::format("plot '{0}.dat' using 1:2 with filledcurves y1=0 fc rgb '#21918c' fs solid 0.6 notitle, "
                        "'{0}.dat' using 1:2 with lines lc rgb '#440154' notitle\n", stem);
    } else {
      gp += plan_axes(v, lo, hi, top) + fmt::format("plot '{}.dat' using 1:2:3 with image notitle\n", stem);
      plan_cases.push_back(stem);
    }
    write_text(plots.dir / (stem + ".gp"), gp);
    md += fmt::format("\n### Case {}\n\n", v.title);
    if (run_gnuplot(plots.dir, stem + ".gp"))
      md += fmt::format("![deposit of case {}: {}, {} m3 binned](plots/{}.png)\n", v.c->id, model_note(v),
                        num(v.plane_strain ? d.volume() * v.width : d.volume()), stem);

    // The side view: the snapshot nearest to row 1's peak load.
    const auto peak = row1_peak(v.c->series);
    double at = NAN;
    std::string why;
    if (peak) {
      at = peak->time;
      why = fmt::format("nearest the peak load on {} at {} s", peak->structure, num(at));
    } else if (const auto t = read_series(v.c->series, "time"), ek = read_series(v.c->series, "kinetic_energy");
               t && ek && !ek->empty() && ek->size() == t->size()) {
      at = (*t)[static_cast<std::size_t>(std::max_element(ek->begin(), ek->end()) - ek->begin())];
      why = fmt::format("nearest the peak kinetic energy at {} s", num(at));
    }
    const auto which = std::isfinite(at) ? nearest_snapshot(v.snapshots, at) : std::nullopt;
    const auto p = which ? read_snapshot(v.particles, which->group) : std::nullopt;
    if (!p || p->size() == 0) continue;
    // Slowest first, so that the fast front is drawn on top; at most 200000 points.
    std::vector<std::array<double, 3>> pts;
    const std::size_t stride = (p->size() + 199999) / 200000;
    for (std::size_t i = 0; i < p->size(); i += stride) {
      const auto u = v.floor.unfold(p->pos[3 * i], p->pos[3 * i + 2]);
      pts.push_back({u[0], u[1], std::hypot(p->vel[3 * i], p->vel[3 * i + 1], p->vel[3 * i + 2])});
    }
    std::stable_sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a[2] < b[2]; });
    double x0 = INFINITY, x1 = -INFINITY, z1 = 0, v1 = 0;
    for (const auto& q : pts) {
      x0 = std::min(x0, q[0]);
      x1 = std::max(x1, q[0]);
      z1 = std::max(z1, q[1]);
      v1 = std::max(v1, q[2]);
    }
    for (const Box& b : v.boxes) {
      x0 = std::min(x0, b.x0);
      x1 = std::max(x1, b.x1);
      z1 = std::max(z1, b.height);
    }
    const double pad = 2 * v.dx;
    std::string dat = fmt::format("# case {} t = {} s: distance along the floor (m), height above it (m), speed (m/s){}\n",
                                  v.c->id, p->time, stride > 1 ? fmt::format(", every {}th particle", stride) : "");
    for (const auto& q : pts) dat += fmt::format("{:.6g} {:.6g} {:.6g}\n", q[0], q[1], q[2]);
    const std::string side = fmt::format("{}-side-{}", name, v.c->id);
    write_text(plots.dir / (side + ".dat"), dat);
    std::string sg = fmt::format("set terminal png size 1000,400 font ',10' noenhanced\nset output '{}.png'\n", side);
    sg += fmt::format("set title 'case {}: t = {} s ({})'\n", gnuplot_quoted(v.title), num(p->time), why) + along_label;
    sg += fmt::format("set ylabel 'height above the floor (m)'\nset cblabel 'speed |v| (m/s)'\nset xrange [{:.6g}:{:.6g}]\n"
                      "set yrange [0:{:.6g}]\nset cbrange [0:{:.6g}]\n", x0 - pad, x1 + pad, 1.1 * z1 + pad, v1 > 0 ? v1 : 1.0);
    sg += std::string(viridis) + draw_structures(v, false, x0 - pad, x1 + pad);
    // Points about 0.6 dx across (a point of size 1 is about 8 pixels; the axes span about 780).
    const double pixels_per_dx = 780.0 * v.dx / (x1 - x0 + 2 * pad);
    sg += fmt::format("plot '{}.dat' using 1:2:3 with points pt 7 ps {:.2f} lc palette notitle\n", side,
                      std::clamp(0.6 * pixels_per_dx / 8.0, 0.15, 1.2));
    write_text(plots.dir / (side + ".gp"), sg);
    if (run_gnuplot(plots.dir, side + ".gp"))
      md += fmt::format("![side view of case {} at t = {} s, {}](plots/{}.png)\n", v.c->id, num(p->time), why, side);
  }

  // A baffle study: every deposit on one page, one colour scale.
  const bool baffle_study = std::any_of(s.axes.begin(), s.axes.end(), [](const std::string& a) {
    return (a.starts_with("baffles") && (a.ends_with(".height") || a.ends_with(".distance"))) || a == "rules.row_spacing";
  });
  if (!baffle_study || views.empty()) return md;
  const std::size_t n = views.size();
  const double panel = 150, head = 40, foot = 50, page = head + foot + panel * static_cast<double>(n);
  std::string gp = fmt::format("set terminal png size 1000,{} font ',10' noenhanced\nset output '{}-deposits.png'\n"
                               "set multiplot title '{}: the deposits at the end, one colour scale'\n", page, name, name);
  gp += "set lmargin at screen 0.08\nset rmargin at screen 0.86\nunset xlabel\nset format x ''\n";
  gp += fmt::format("set colorbox user origin screen 0.9,{:.4f} size screen 0.02,{:.4f}\n", foot / page, panel * n / page - 0.02);
  for (std::size_t k = 0; k < n; ++k) {
    const CaseView& v = views[k];
    const double y_top = 1 - (head + panel * k) / page, y_bottom = 1 - (head + panel * (k + 1)) / page;
    gp += "unset object\nunset arrow\nunset label\n";
    gp += fmt::format("set tmargin at screen {:.4f}\nset bmargin at screen {:.4f}\n", y_top - 20 / page, y_bottom + 6 / page);
    if (k + 1 == n) gp += std::string("set format x '%g'\n") + along_label;
    gp += fmt::format("set title 'case {} ({})' offset 0,-0.6\n", gnuplot_quoted(v.title), model_note(v));
    if (v.plane_strain) {  // uniform across the width: its profile drawn over the width
      std::string dat;
      const Deposit& d = deposits[k];
      for (const double y : {0.0, v.width}) {
        for (std::size_t ix = 0; ix < d.nx; ++ix)
          dat += fmt::format("{:.6g} {:.6g} {}\n", d.x0 + (ix + 0.5) * d.cell, y, d.at(ix, 0) > 0 ? num(d.at(ix, 0)) : "NaN");
        dat += "\n";
      }
      write_text(plots.dir / fmt::format("{}-deposit-{}-plan.dat", name, v.c->id), dat);
    }
    gp += plan_axes(v, lo, hi, top);
    gp += k == 0 ? "" : "unset colorbox\n";
    gp += fmt::format("plot '{}-deposit-{}{}.dat' using 1:2:3 with image notitle\n", name, v.c->id, v.plane_strain ? "-plan" : "");
  }
  gp += "unset multiplot\n";
  write_text(plots.dir / (name + "-deposits.gp"), gp);
  if (run_gnuplot(plots.dir, name + "-deposits.gp"))
    md += fmt::format("\n### All deposits\n\n![the deposits of all cases on one colour scale](plots/{}-deposits.png)\n", name);
  return md;
}

std::string section_plots(const Plots& plots) {
  std::string md = "\n## Plots\n\n";
  if (plots.images.empty()) md += "No finished case to plot.\n";
  for (const auto& i : plots.images) md += "![" + i + "\n";
  return md;
}

}  // namespace

int cmd_report(const std::filesystem::path& db, const std::string& design_arg, const std::filesystem::path& out_dir,
               const std::filesystem::path& project, bool partial) {
  if (!std::filesystem::exists(db)) fail("study report", "--db", db.string(), "an existing database (run the study first)");
  Store store(db.string());
  std::string name = design_arg;
  if (store.query("SELECT 1 FROM studies WHERE name = ?1", {design_arg}).rows.empty())
    name = load_design(find_design(design_arg, project)).name;
  StudyData s;
  s.partial = partial;
  load_study(store, db, name, design_arg, s);

  std::string md = section_header(s, db);
  md += section_cases(s);
  md += section_check_dams(s);
  md += section_critical_height(s);
  md += section_structures(s);
  Plots plots{out_dir / "plots", {}};
  std::filesystem::create_directories(plots.dir);
  plot_trends(s, plots);
  plot_case_series(s, plots);
  plot_cost(s, plots);
  md += section_convergence(s, plots);
  md += section_numerics(s);
  md += section_pressure(s, plots);
  md += section_pictures(s, plots);
  md += section_plots(plots);

  write_text(out_dir / (name + ".md"), md);
  write_text(out_dir / (name + ".csv"), format_csv(store.query(fmt::format("SELECT * FROM \"v_{}\"", column_name(name)))));
  std::fprintf(stdout, "%s\n", (out_dir / (name + ".md")).string().c_str());
  return 0;
}

}  // namespace study
