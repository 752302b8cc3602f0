#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "design.hpp"
#include "error.hpp"
#include "keys.hpp"
#include "rules.hpp"
#include "series.hpp"
#include "store.hpp"

namespace study {

CriticalHeight critical_height(const std::vector<double>& xs, const std::vector<double>& ys, const std::vector<double>& lo,
                               const std::vector<double>& hi, double tol) {
  CriticalHeight out;
  const std::size_t n = xs.size();
  if (ys.size() != n || lo.size() != n || hi.size() != n || n < 2) return out;
  std::optional<std::size_t> found;
  for (std::size_t k = n - 1; k-- > 0;) {
    const double drop = ys[k] - ys[k + 1];
    if (!(ys[k] > 0 && drop > tol * ys[k])) {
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

std::optional<std::size_t> critical_index(const std::vector<double>& xs, const std::vector<double>& ys, double tol) {
  return critical_height(xs, ys, ys, ys, tol).index;
}

std::optional<PaperRatio> paper_ratio(const std::vector<double>& volume_past, double threshold,
                                      const std::vector<double>& depth, const std::vector<double>& depth_lo,
                                      const std::vector<double>& depth_hi, double h, double h_lo, double h_hi) {
  if (!(h > 0 && h_lo > 0)) return std::nullopt;
  for (std::size_t k = volume_past.size(); k-- > 0;)
    if (volume_past[k] <= threshold && k < depth.size() && std::isfinite(depth[k]))
      return PaperRatio{k, depth[k] / h, depth_lo[k] / h_hi, depth_hi[k] / h_lo};
  return std::nullopt;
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
  int replicas = 1, replicas_done = 0;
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

// The replicas of one case (replica 0 first) as one: replica 0's identity, scene, series and
// Eq. 34 rows, each metric's mean over the done replicas with its range (the largest load on
// one structure and each row's load taken per replica first), and the mean wall time. Done
// when every replica is; a case none of whose replicas is done keeps replica 0's metrics.
CaseData aggregate(const std::vector<CaseData>& reps) {
  std::vector<CaseData> rs = reps;
  for (CaseData& r : rs) {
    if (const auto f = single_structure_peak_force(r.m)) r.m[max_force_key] = *f;
    for (const auto& [row, f] : row_forces(r)) r.m[row_force_key(row)] = f;
  }
  CaseData c = rs.front();
  c.replicas = static_cast<int>(rs.size());
  c.replicas_done = static_cast<int>(std::count_if(rs.begin(), rs.end(), [](const CaseData& r) { return r.status == "done"; }));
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

const char* png_terminal = "set terminal png size 800,500 font ',10' noenhanced\n";

// Metrics compared across resolutions: physical results, not bookkeeping.
bool is_result(const std::string& k) {
  for (const char* p : {"runout_m", "front_position_m", "time_to_rest_s", "energy.", "gauge.", "structure.", "flow_plane."})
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

// The finished main cases with a number on `axis`, grouped by their other parameters (the
// label above), each group in ascending `axis`.
std::map<std::string, std::vector<const CaseData*>> groups_along(const StudyData& s, const std::string& axis, bool compact) {
  std::map<std::string, std::vector<const CaseData*>> groups;
  for (const auto* c : s.main_cases)
    if (c->status == "done" && c->values.count(axis)) groups[label(*c, s.axes, axis, compact)].push_back(c);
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
  for (const auto& er : store.query("SELECT alpha, density_kgpm3, velocity_mps, depth_m, width_m, beta_deg, force_n, "
                                    "peak_force_n, ratio FROM eq34 WHERE case_id = ?1 ORDER BY alpha", {c.id}).rows) {
    std::vector<double> v;
    for (const auto& cell : er) v.push_back(cell.number().value_or(NAN));
    c.eq34.push_back(v);
  }
  return c;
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
  for (const auto& g : order) s.cases.push_back(aggregate(replicas.at(g)));
  for (const auto& c : s.cases) (c.role == "case" ? s.main_cases : s.companions).push_back(&c);
  for (const auto& c : s.cases)
    for (const auto& [k, v] : c.m)
      if (k.starts_with("flow_plane.") && k.ends_with(".peak_m3ps")) s.planes.insert(k.substr(11, k.size() - 11 - 10));
  s.runout_reached = std::any_of(s.main_cases.begin(), s.main_cases.end(), [](auto* c) { return c->metric("runout_m") > 0; });
  s.ykey = s.runout_reached ? "runout_m" : "front_position_m";
  s.ylabel = s.runout_reached ? "run-out" : "front position";
}

// The title, the description, the counts and the design's axes, sets and rules.
std::string section_header(const StudyData& s, const std::filesystem::path& db) {
  const Design& d = s.design;
  const auto count = [&](const char* status) {
    return std::count_if(s.cases.begin(), s.cases.end(), [&](const CaseData& c) { return c.status == status; });
  };
  std::string md = fmt::format("# Study {}\n\n", s.name);
  if (!d.description.empty()) md += d.description + "\n\n";
  md += fmt::format("Design `{}`, {} `{}`. {} cases and {} Eq. 34 companions: {} done, {} failed, {} pending. "
                    "Written by `study report` from `{}` alone.\n\n",
                    d.source, d.scene_paths.size() > 1 ? "scenes" : "scene", s.scene_path, s.main_cases.size(),
                    s.companions.size(), count("done"), count("failed"), s.cases.size() - count("done") - count("failed"),
                    db.filename().string());
  for (const auto& a : d.sweep) md += fmt::format("- sweep `{}` = {}\n", a.key, format_value(a.values));
  for (const auto& a : d.zip) md += fmt::format("- zip `{}` = {}\n", a.key, format_value(a.values));
  for (auto&& [k, v] : d.set) md += fmt::format("- set `{}` = {}\n", k.str(), format_value(v));
  for (auto&& [k, v] : d.rules) md += fmt::format("- rule `{}` = {}\n", k.str(), format_value(v));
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
      r.push_back(c.eq34.size() >= 2 ? fmt::format("{}–{}", num(c.eq34.front()[6]), num(c.eq34.back()[6])) : "–");
      r.push_back(c.eq34.size() >= 2 ? fmt::format("{}–{}", num(c.eq34.back()[8]), num(c.eq34.front()[8])) : "–");
    }
    for (const char* k : {"energy.potential_initial_j", "energy.kinetic_peak_j", "energy.dissipated_final_j", "time_to_rest_s"})
      r.push_back(c.cell(k));
    for (const auto& p : s.planes) r.push_back(c.cell("flow_plane." + p + ".peak_m3ps"));
    rows.push_back(std::move(r));
  }
  std::string md = "## Cases\n\nSpeed against error: each row gives the model the run used, its particle-steps and its wall "
                   "time next to its results. Peak F of a row is the row's total (all its baffles, whole flume width); Eq. 34 "
                   "and its ratio are for one structure (w = one baffle's width, or the flume's for a dam)." +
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

// The upstream gauge of a baffle scene: the last gauge before row 1's upstream face; and the
// last row's flow plane: the first flow plane at or past the last row's upstream face.
struct BaffleProbes {
  std::string gauge, plane;
  double row1 = NAN, last_row = NAN;
};
BaffleProbes baffle_probes(const toml::table& scene) {
  BaffleProbes b;
  const auto rows_of = [&](const char* key) {
    const toml::node* n = scene.get(key);
    return n && n->as_array() ? n->as_array() : nullptr;
  };
  const toml::array* rows = rows_of("baffles");
  if (!rows || rows->empty()) return b;
  for (const auto& r : *rows)
    if (const auto d = as_number(r.as_table()->get("distance"))) {
      b.row1 = std::isfinite(b.row1) ? std::min(b.row1, *d) : *d;
      b.last_row = std::isfinite(b.last_row) ? std::max(b.last_row, *d) : *d;
    }
  double best = -INFINITY;
  if (const toml::array* g = rows_of("gauges"))
    for (const auto& x : *g)
      if (const auto d = as_number(x.as_table()->get("distance")); d && *d < b.row1 && *d > best) {
        best = *d;
        b.gauge = x.as_table()->get("name")->value_or(std::string());
      }
  best = INFINITY;
  if (const toml::array* p = rows_of("flow_planes"))
    for (const auto& x : *p)
      if (const auto d = as_number(x.as_table()->get("distance")); d && *d >= b.last_row - 1e-9 && *d < best) {
        best = *d;
        b.plane = x.as_table()->get("name")->value_or(std::string());
      }
  return b;
}

// Two rules for the critical baffle height, per group of the other parameters: the sweep rule
// (the smallest H beyond which the trend metric stops falling, counting a fall only where it
// exceeds the replicas' spread) and the paper's ratio (the upstream depth that the tallest
// non-overflowing baffles hold back over the companion's approach depth).
std::string section_critical_height(const StudyData& s) {
  std::string height_axis;
  for (const auto& a : s.axes)
    if (a.starts_with("baffles") && a.ends_with(".height")) height_axis = a;
  if (height_axis.empty()) return "";
  const double tol = s.design.critical_tolerance;
  std::string md = fmt::format(
      "\n## Critical baffle height\n\nTwo rules. **Sweep rule**: the smallest swept H beyond which `{}`{} falls by less "
      "than {:.0f}% per step; a step that falls by more counts only where it exceeds the replicas' spread (the ranges "
      "of the two heights do not overlap); where such a fall lies within the spread, the spread swamps the trend and "
      "no height is named. **The paper's ratio** (Sec. 4): the largest depth at the gauge before row 1 in the tallest "
      "case that does not overflow (the volume past the last row's flow plane at most {} of the released volume), "
      "divided by the approach depth h of the companion without baffles at the first row (its gauge's largest depth); "
      "its range is [depth min / h max, depth max / h min] over the replicas.\n\n",
      s.ykey, s.runout_reached ? "" : " (no case put material past the toe, so the front's final distance from the gate stands for run-out)",
      100 * tol, num(s.design.overflow_fraction));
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
      if (c->id == list.front()->companion_id && c->status == "done") comp = c;
    const std::string hkey = comp ? "gauge." + list.front()->companion_gauge + ".max_depth_m" : "";
    const double h = comp ? comp->metric(hkey) : NAN;
    const auto k = critical_height(xs, ys, lo, hi, tol);
    const bool spread = std::any_of(list.begin(), list.end(), [](auto* c) { return c->replicas_done > 1; });
    md += fmt::format("- {}: sweep rule{}: ", g.empty() ? "all cases" : g, spread ? "" : " (one run per case: no spread measured)");
    if (k.index)
      md += fmt::format("critical H = {} m{}: {} falls by less than {:.0f}% beyond it.\n", num(xs[*k.index]),
                        std::isfinite(h) ? fmt::format(" (H/h = {}, h = {} m)", num(xs[*k.index] / h), comp->cell(hkey)) : "",
                        s.ylabel, 100 * tol);
    else if (k.swamped)
      md += fmt::format("the replicas' spread swamps the trend: from H = {} to {} m, {} goes from {} to {}, a change within "
                        "the spread; no height is named.\n",
                        num(xs[k.step]), num(xs[k.step + 1]), s.ylabel, list[k.step]->cell(s.ykey),
                        list[k.step + 1]->cell(s.ykey));
    else md += fmt::format("not reached: {} still falls by more than {:.0f}% at the tallest baffles.\n", s.ylabel, 100 * tol);

    const BaffleProbes probes = baffle_probes(list.front()->scene);
    const auto released = as_number(list.front()->scene.at_path("container.volume").node());
    md += "  - the paper's ratio: ";
    if (probes.gauge.empty() || probes.plane.empty() || !released) {
      md += fmt::format("not available: the scene needs {}.\n",
                        probes.gauge.empty() ? "a gauge before row 1" : probes.plane.empty() ? "a flow plane at or past the last row" : "[container] volume");
      continue;
    }
    if (!std::isfinite(h)) {
      md += "not available: no finished companion (an [eq34] table gives one).\n";
      continue;
    }
    const std::string dkey = "gauge." + probes.gauge + ".max_depth_m", vkey = "flow_plane." + probes.plane + ".volume_m3";
    std::vector<double> past, depth, depth_lo, depth_hi;
    for (const auto* c : list) {
      past.push_back(c->high(vkey));
      depth.push_back(c->metric(dkey));
      depth_lo.push_back(c->low(dkey));
      depth_hi.push_back(c->high(dkey));
    }
    const double threshold = s.design.overflow_fraction * *released;
    const auto r = paper_ratio(past, threshold, depth, depth_lo, depth_hi, h, comp->low(hkey), comp->high(hkey));
    if (!r) {
      md += fmt::format("every case overflows: more than {} m3 passed `{}` in each.\n", num(threshold), probes.plane);
      continue;
    }
    const CaseData& c = *list[r->index];
    md += fmt::format("H/h = {}{} at H = {} m, the tallest case that does not overflow ({} m3 past `{}`, at most {} m3): "
                      "gauge `{}` holds back {} m, the companion's approach depth h = {} m.\n",
                      num(r->ratio), r->lo < r->hi ? fmt::format(" ({}–{})", num(r->lo), num(r->hi)) : "", num(xs[r->index]),
                      c.cell(vkey), probes.plane, num(threshold), probes.gauge, c.cell(dkey), comp->cell(hkey));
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
    if (c.status != "done") continue;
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
      // Then the replicas' range of the trend metric and of the force (error bars).
      for (const double v : {c->low(s.ykey), c->high(s.ykey), c->low(max_force_key), c->high(max_force_key)})
        dat += " " + (std::isfinite(v) ? num(v) : std::string("nan"));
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
    int column = 6;
    for (const auto& p : s.planes)
      volume_plot += fmt::format("{}'{}-trend.dat' index {} using 1:{} with linespoints title 'past {} ({})'",
                                 volume_plot.empty() ? "" : ", ", name, index, column++, p, title);
    ++index;
  }
  write_text(plots.dir / (name + "-trend.dat"), dat);
  std::string gp = png_terminal;
  gp += fmt::format("set output '{}-trend.png'\nset xlabel '{}'\nset ylabel '{}'\nset grid\nset key outside bottom center\n"
                    "set title '{}: {} against {}'\nplot {}\n", name, trend_axis, s.ykey, name, s.ykey, trend_axis, plot);
  if (forces)
    gp += fmt::format("set output '{}-force.png'\nset ylabel 'peak force on one baffle or dam (N)'\nset title '{}: peak force on one structure and the Eq. 34 band'\nplot {}\n",
                      name, name, force_plot);
  if (!volume_plot.empty())
    gp += fmt::format("set output '{}-volume.png'\nset ylabel 'volume past the plane at the end (m3)'\n"
                      "set title '{}: volume past each flow plane'\nplot {}\n", name, name, volume_plot);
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
    gp += fmt::format("set output '{0}.png'\nset xlabel 'time (s)'\nset ylabel 'energy (J)'\nset grid\n"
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

// Richardson extrapolation and the GCI of every result over the three finest Δx of each group,
// and the error of the first extrapolated metric against wall time.
std::string section_convergence(const StudyData& s, Plots& plots) {
  const std::string dx = "resolution.dx";
  if (std::find(s.axes.begin(), s.axes.end(), dx) == s.axes.end()) return "";
  const std::string& name = s.name;
  std::string md = "\n## Convergence in Δx\n\n";
  std::string err_dat, err_plot;
  int index = 0;
  for (const auto& [g, list] : groups_along(s, dx, false)) {
    md += fmt::format("### {}\n\n", g.empty() ? "all cases" : g);
    if (list.size() < 3) {
      md += fmt::format("{} finished resolutions: Richardson extrapolation needs 3.\n\n", list.size());
      continue;
    }
    std::vector<std::string> h{"metric"};
    for (const auto* c : list) h.push_back(fmt::format("Δx = {}", num(c->values.at(dx))));
    for (const char* col : {"order p", "extrapolated", "GCI (finest)"}) h.push_back(col);
    std::vector<std::vector<std::string>> cr;
    std::string first_metric;
    double first_ext = NAN;
    for (const auto& [k, v] : list.front()->m) {
      if (!is_result(k) || !std::all_of(list.begin(), list.end(), [&](auto* c) { return c->m.count(k) > 0; })) continue;
      std::vector<std::string> r{"`" + k + "`"};
      for (const auto* c : list) r.push_back(num(c->metric(k)));
      const auto rr = richardson(list[0]->values.at(dx), list[0]->metric(k), list[1]->values.at(dx), list[1]->metric(k),
                                 list[2]->values.at(dx), list[2]->metric(k));
      if (rr) {
        r.push_back(num(rr->order) + (rr->oscillatory ? " (oscillating)" : ""));
        r.push_back(num(rr->extrapolated));
        r.push_back(fmt::format("{:.2g}%", 100 * rr->gci_fine));
        if (first_metric.empty() && std::isfinite(rr->extrapolated) && rr->extrapolated != 0) {
          first_metric = k;
          first_ext = rr->extrapolated;
        }
      } else {
        for (int i = 0; i < 3; ++i) r.push_back("–");
      }
      cr.push_back(std::move(r));
    }
    md += table_md(h, cr) + "\n";
    if (std::any_of(cr.begin(), cr.end(), [](const auto& r) { return r[r.size() - 3].find("oscillating") != std::string::npos; }))
      md += "Oscillating: the differences change sign between the resolutions; the order, the Richardson value and "
            "the GCI are then not reliable (Celik et al. 2008). A structure the flow did not reach at one Δx has 0 there.\n\n";
    if (!first_metric.empty()) {
      err_dat += fmt::format("# {} ({})\n", g.empty() ? "all" : g, first_metric);
      for (const auto* c : list) err_dat += fmt::format("{} {}\n", c->wall, std::abs(c->metric(first_metric) - first_ext) / std::abs(first_ext));
      err_dat += "\n\n";
      err_plot += fmt::format("{}'{}-error.dat' index {} using 1:2 with linespoints title '{} {}'", index ? ", " : "", name, index,
                              first_metric, g);
      ++index;
    }
  }
  if (index > 0) {
    write_text(plots.dir / (name + "-error.dat"), err_dat);
    write_text(plots.dir / (name + "-error.gp"),
               std::string(png_terminal) +
                   fmt::format("set output '{}-error.png'\nset logscale xy\nset xlabel 'wall time (s)'\nset ylabel "
                               "'relative error against the Richardson value'\nset grid\nset key outside bottom center\n"
                               "set title '{}: error against wall time'\nplot {}\n", name, name, err_plot));
    if (run_gnuplot(plots.dir, name + "-error.gp")) plots.images.push_back(fmt::format("error against wall time](plots/{}-error.png)", name));
  }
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
    if (c.status != "done" || c.series.empty() || !std::filesystem::exists(c.series)) continue;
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
    std::size_t top = 0;
    for (std::size_t k = 0; k < prof->height.size(); ++k) {
      dat += fmt::format("{:.6g} {:.6g}\n", prof->pressure[k] / 1000.0, prof->height[k]);
      if (prof->pressure[k] > prof->pressure[top]) top = k;
    }
    dat += "\n\n";
    plot += fmt::format("{}'{}-pressure.dat' index {} using 1:2 with linespoints title '{} {} (t = {} s)'", index ? ", " : "",
                        name, index, c.id, params, num(prof->time));
    pr.push_back({"`" + c.id + "`", params.empty() ? c.role : params, "`" + structure + "`", num(prof->time), num(prof->force),
                  num(prof->pressure[top] / 1000.0), num(prof->height[top]), num(prof->height.back())});
    ++index;
  }
  std::string md;
  if (index > 0 || !unloaded.empty()) {
    md += "\n## Pressure on row 1 at peak force\n\nThe pressure lattice on the upstream face of row 1's first baffle "
          "(or of the first check dam), averaged across the face at each height, at the sample of that structure's "
          "largest force (series.h5).\n\n";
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
                               "set grid\nset key outside bottom center\nset title '{}: pressure on row 1 at peak force'\nplot {}\n",
                               name, name, plot));
    if (run_gnuplot(plots.dir, name + "-pressure.gp"))
      plots.images.push_back(fmt::format("pressure profile on row 1 at peak force](plots/{}-pressure.png)", name));
  }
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
               const std::filesystem::path& project) {
  if (!std::filesystem::exists(db)) fail("study report", "--db", db.string(), "an existing database (run the study first)");
  Store store(db.string());
  std::string name = design_arg;
  if (store.query("SELECT 1 FROM studies WHERE name = ?1", {design_arg}).rows.empty())
    name = load_design(find_design(design_arg, project)).name;
  StudyData s;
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
  md += section_convergence(s, plots);
  md += section_pressure(s, plots);
  md += section_plots(plots);

  write_text(out_dir / (name + ".md"), md);
  write_text(out_dir / (name + ".csv"), format_csv(store.query(fmt::format("SELECT * FROM \"v_{}\"", column_name(name)))));
  std::fprintf(stdout, "%s\n", (out_dir / (name + ".md")).string().c_str());
  return 0;
}

}  // namespace study
